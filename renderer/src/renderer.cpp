// Placeholder translation unit: the raycaster arrives with its issue.
namespace gazecast::renderer {
int module_version() { return 0; }
}  // namespace gazecast::renderer
