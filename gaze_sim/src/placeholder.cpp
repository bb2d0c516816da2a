namespace gazecast::gaze { int module_version() { return 0; } }
