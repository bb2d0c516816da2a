#pragma once
// The git commit gazecast-bench was built from, for the benchmarks' JSON reports (bench adapt,
// bench render: "commit" and "commit_dirty"). Written at every build (bench/build_commit.cmake),
// not at configure time, so that a rebuild after a commit reports the new one.

namespace gazecast::bench {

// 40 hex digits; "unknown" when built outside a git checkout (or without git).
const char* build_commit();
// Whether tracked files differed from that commit at build time: the binary is then not the
// commit's code.
bool build_commit_dirty();

}  // namespace gazecast::bench
