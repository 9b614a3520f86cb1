// libFuzzer target: the DIC field readers of calib/field_io (CSV, DICe solution, world CSV and, when
// built with matio, GeoPIV-RG .mat). CAMRIG_FUZZ_FIELD selects the reader at build time.
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include "calib/field_io.h"
#include "tests/fuzz/fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  camrig::fuzz::MemoryFile file(data, size);
  if (!file.ok()) return 0;
  using namespace camrig::calib;
#if CAMRIG_FUZZ_FIELD == 1
  auto field = ReadPixelCsv(file.path());
  auto world = ReadWorldCsv(file.path());
  (void)world;
#elif CAMRIG_FUZZ_FIELD == 2
  auto field = ReadDiceSolution(file.path());
#else
  auto field = ReadGeoPivMat(file.path(), GeoPivOptions{});
#endif
  if (field.ok()) {
    double sum = 0;  // touch every value read: ASan sees any read past what was parsed
    for (const PixelPoint& p : field->points)
      sum += p.pixel.x() + p.pixel.y() + static_cast<double>(p.fields.size());
    (void)sum;
  } else if (field.error().message().empty()) {
    std::abort();  // an error always says what is wrong
  }
  return 0;
}
