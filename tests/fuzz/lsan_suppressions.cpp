// Leaks of the libraries below the readers that no caller can avoid, suppressed by the frame
// that makes them so that every other leak still fails a harness:
// - teem (libteem 1.11, Debian bookworm): nrrdRead's error paths for some malformed headers
//   drop the airArray of its line buffer (88 + 4096 bytes per failed open).
extern "C" const char* __lsan_default_suppressions() { return "leak:_nrrdRead\n"; }
