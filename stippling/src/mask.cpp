// Placeholder translation unit: the stippler arrives with its issue.
namespace gazecast::stippling {
int module_version() { return 0; }
}  // namespace gazecast::stippling
