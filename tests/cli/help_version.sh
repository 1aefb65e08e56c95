#!/usr/bin/env bash
# --help and --version print to stdout and exit 0; a bad option exits 64 with the reason on stderr.
set -u
gait="$1"
fail() { echo "FAIL: $*"; exit 1; }
out=$("$gait" --help 2>/dev/null) || fail "--help exited $?"
grep -q "Usage:" <<<"$out" || fail "--help printed no usage to stdout"
out=$("$gait" --version 2>/dev/null) || fail "--version exited $?"
grep -qE '^gait [0-9]+\.[0-9]+\.[0-9]+' <<<"$out" || fail "--version printed '$out'"
"$gait" --no-such-option >/dev/null 2>/tmp/gait_err_$$; rc=$?
[ "$rc" -eq 64 ] || fail "bad option exited $rc, expected 64"
grep -q "no-such-option" /tmp/gait_err_$$ || fail "bad option: reason not on stderr"
rm -f /tmp/gait_err_$$
echo "ok"
