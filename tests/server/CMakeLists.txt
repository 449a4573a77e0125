# End-to-end tests of the executables (semmap CLI, semmapd).
semmap_add_test_suite(semmap_server_tests LIBS semmap::mapstore)
target_sources(semmap_server_tests PRIVATE
)
