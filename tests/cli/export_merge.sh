#!/usr/bin/env bash
# gait merge: shards (a library and a single table) into one sorted library; conflicts (65),
# missing shards (66), uncreatable output (73).
set -u
gait="$1" source_dir="$2" binary_dir="$3"
fail() { echo "FAIL: $*"; exit 1; }
work="$binary_dir/test-scratch/cli-merge"
rm -rf "$work" && mkdir -p "$work"
fixture="$binary_dir/tests/test_io_fixture"
[ -x "$fixture" ] || fail "fixture writer $fixture not built"
GAIT_IO_FIXTURE_DIR="$work" "$fixture" >"$work/fixture.log" 2>&1 || fail "fixture writer failed: $(cat "$work/fixture.log")"

expect_exit() {
  local expected="$1" what="$2"; shift 2
  "$@" >"$work/out" 2>"$work/err"; local rc=$?
  [ "$rc" -eq "$expected" ] || fail "$what: exit $rc, expected $expected; stderr: $(cat "$work/err")"
}

# Out of order on the command line, and shard_a given twice (identical gaits collapse).
expect_exit 0 "merge" "$gait" merge "$work/shard_b.h5" "$work/shard_a.h5" "$work/shard_a.h5" -o "$work/library.h5"
grep -q "3 gaits" "$work/out" || fail "merge summary: $(cat "$work/out")"
if [ -x /usr/bin/h5dump ]; then
  /usr/bin/h5dump -d /library/speeds "$work/library.h5" | tr -d ' \n' | grep -q '(0):1,1.2,1.4}' \
    || fail "speeds are not sorted [1, 1.2, 1.4]: $(/usr/bin/h5dump -d /library/speeds "$work/library.h5")"
  /usr/bin/h5dump -a /schema "$work/library.h5" | grep -q '"gait-library"' || fail "library schema attribute"
fi
expect_exit 0 "merge a merged library again" "$gait" merge "$work/library.h5" "$work/shard_b.h5" -o "$work/again.h5"

expect_exit 65 "conflicting gaits at one speed" "$gait" merge "$work/shard_a.h5" "$work/shard_conflict.h5" -o "$work/x.h5"
grep -q "1.2 m/s" "$work/err" || fail "conflict message does not name the speed: $(cat "$work/err")"
expect_exit 66 "missing shard" "$gait" merge "$work/shard_a.h5" "$work/nope.h5" -o "$work/x.h5"
expect_exit 65 "corrupt shard" "$gait" merge "$work/shard_a.h5" "$work/truncated.h5" -o "$work/x.h5"
expect_exit 73 "uncreatable output" "$gait" merge "$work/shard_a.h5" -o "$work/no/dir/x.h5"
expect_exit 64 "no shards" "$gait" merge -o "$work/x.h5"
[ ! -e "$work/x.h5" ] || fail "a failed merge left an output file"
echo "ok"
