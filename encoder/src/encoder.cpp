// Placeholder translation unit: the encoder arrives with its issue.
namespace gazecast::encoder {
int module_version() { return 0; }
}  // namespace gazecast::encoder
