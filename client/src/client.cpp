// Placeholder translation unit: the wall client arrives with its issue.
namespace gazecast::client {
int module_version() { return 0; }
}  // namespace gazecast::client
