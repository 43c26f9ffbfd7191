// Leaks of the libraries below the readers that no caller can avoid, suppressed by the frame
// that makes them so that every other leak still fails a harness:
// - teem (libteem 1.11, Debian bookworm): nrrdRead's error paths for some malformed headers
//   drop the airArray of its line buffer (88 + 4096 bytes per failed open). teem has no frame
//   pointers, so the stack LeakSanitizer records ends at the allocator: the suppression names
//   teem's array functions, which gridleap never calls itself.
extern "C" const char* __lsan_default_suppressions() {
  return "leak:airArrayNew\n"
         "leak:airArrayLenSet\n";
}
