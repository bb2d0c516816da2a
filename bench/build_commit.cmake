# Run at every build of gazecast-bench (cmake -P, bench/CMakeLists.txt): writes OUT from IN with the
# git commit of the checkout at SOURCE_DIR and whether its tracked files differed from it, so that a
# benchmark's JSON says which code it measured. configure_file leaves OUT untouched when nothing
# changed: a build on the same commit recompiles nothing.
execute_process(COMMAND git -C "${SOURCE_DIR}" rev-parse HEAD
                OUTPUT_VARIABLE GAZECAST_COMMIT OUTPUT_STRIP_TRAILING_WHITESPACE
                RESULT_VARIABLE head_rc ERROR_QUIET)
set(GAZECAST_COMMIT_DIRTY false)
if(NOT head_rc EQUAL 0 OR GAZECAST_COMMIT STREQUAL "")
  set(GAZECAST_COMMIT "unknown")
else()
  execute_process(COMMAND git -C "${SOURCE_DIR}" status --porcelain --untracked-files=no
                  OUTPUT_VARIABLE changes RESULT_VARIABLE status_rc ERROR_QUIET)
  if(NOT status_rc EQUAL 0 OR NOT changes STREQUAL "")
    set(GAZECAST_COMMIT_DIRTY true)
  endif()
endif()
configure_file("${IN}" "${OUT}" @ONLY)
