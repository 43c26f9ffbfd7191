#include "store/importer.h"
#include "store/source_reader.h"

namespace gridleap {

// Kept apart from importer.cpp so that users of the reader overload alone do not pull in
// every input format.
ImportResult import_volume(const std::string& input, const RawOptions& raw, const ImportOptions& opts,
                           const std::string& out_path) {
  if (input.rfind("procedural:", 0) == 0) {
    SourceReader reader(open_source(input));
    return import_volume(reader, opts, out_path);
  }
  auto reader = open_volume(input, raw);
  return import_volume(*reader, opts, out_path);
}

}  // namespace gridleap
