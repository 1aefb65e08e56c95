#!/usr/bin/env bash
# Installs gait into a scratch prefix and builds a downstream project with find_package(gait).
set -eu
source_dir="$2"; binary_dir="$3"
work="$binary_dir/test-scratch/packaging"
rm -rf "$work"; mkdir -p "$work"
cmake --install "$binary_dir" --prefix "$work/prefix" > "$work/install.log"
cmake -S "$source_dir/tests/packaging" -B "$work/build" -DCMAKE_PREFIX_PATH="$work/prefix" > "$work/configure.log"
cmake --build "$work/build" > "$work/build.log"
LD_LIBRARY_PATH="$work/prefix/lib" "$work/build/downstream"
