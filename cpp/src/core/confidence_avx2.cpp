// The batch confidence kernels compiled with -mavx2 (4 skeletons per vector); confidence.cpp
// calls them only where the CPU has AVX2.
#include "confidence_kernels.hpp"

namespace mvmocap::detail {

static_assert(Lanes<Pack>::count == 4, "this file must be compiled with -mavx2");

void batch_terms_avx2(const ConfidencePlan& plan, bool rom, int count, std::size_t stride, const double* positions,
                      const std::uint8_t* states, double* out) {
  batch_terms_over<Pack>(plan, rom, count, stride, positions, states, out);
}

}  // namespace mvmocap::detail
