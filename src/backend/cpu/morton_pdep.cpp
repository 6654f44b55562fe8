// The Morton stage's 63-bit codes with BMI2, where the CPU runs it fast: each axis's 21-bit cell
// spread to every third bit by one bit deposit (PDEP) instead of two lookups in the 16 KB
// spread table and their shifts and ors (core/morton.hpp). The cells come from the same SSE
// arithmetic (detail::simd_cells21), and PDEP into the mask of every third bit is exactly
// spread_bits_21, so the codes are the table's bit for bit (tests/test_morton.cpp compares
// them). Only this loop is compiled for BMI2 (a target attribute, not a flag on the file), and
// it runs only after the check below.
#include "core/morton.hpp"

#if HLBVH_PDEP_MORTON
#include <cpuid.h>
#include <immintrin.h>

#include <cstdint>

#include "core/cpu_features.hpp"

namespace hlbvh::core::detail {

namespace {

/// AMD processors before family 0x19 (Zen 3) decode PDEP to microcode whose time grows with
/// the mask's set bits (dozens to hundreds of cycles: far slower than the table).
bool slow_pdep_vendor() {
  unsigned eax = 0, ebx = 0, ecx = 0, edx = 0;
  if (!__get_cpuid(0, &eax, &ebx, &ecx, &edx)) return true;
  const bool amd = ebx == 0x68747541u && edx == 0x69746e65u && ecx == 0x444d4163u;  // "AuthenticAMD"
  if (!amd) return false;
  if (!__get_cpuid(1, &eax, &ebx, &ecx, &edx)) return true;
  const unsigned base = (eax >> 8) & 0xfu;
  const unsigned family = base == 0xfu ? base + ((eax >> 20) & 0xffu) : base;
  return family < 0x19u;
}

constexpr std::uint64_t kEveryThird = 0x1249249249249249ull;  // bits 0, 3, ..., 60: z's; y's << 1, x's << 2

/// Where an axis's cell bits go in the code, and how many of its lowest bits the code drops.
struct AxisDeposit {
  std::uint64_t mask;
  int dropped;
};

/// The axis whose plain code bits are `mask`, in codes with the size field s (SizeField): the
/// bits above the field stay, the ones below move down by s.bits, the lowest s.bits of the
/// code are dropped (insert_size_class). The move keeps the bits' order, so depositing the
/// cell less its dropped bits into the moved mask puts every bit where the insert would.
inline AxisDeposit sized_deposit(std::uint64_t mask, const SizeField& s) {
  if (s.bits == 0) return {mask, 0};
  const std::uint64_t dropped = mask & ((std::uint64_t{1} << s.bits) - 1);
  return {(mask & s.keep) | ((mask >> s.bits) & s.below), __builtin_popcountll(dropped)};
}

/// The loop, with the size class (kSized) or without; `frame` is a local copy, since the code
/// stores could alias the caller's.
template <bool kSized>
__attribute__((target("bmi2"))) inline void pdep_loop(const Aabb* boxes, std::uint64_t* codes, std::uint32_t n,
                                                      const MortonFrame frame) {
  const SizeField field = kSized ? frame.size : SizeField{};  // plain: constant masks, no shifts
  const AxisDeposit dx = sized_deposit(kEveryThird << 2, field), dy = sized_deposit(kEveryThird << 1, field),
                    dz = sized_deposit(kEveryThird, field);
  for (std::uint32_t i = 0; i < n; ++i) {
    const SimdSweep::Box box = SimdSweep::load(boxes[i]);
    const __m128i cell = simd_cells21(box, frame);
    const auto x = static_cast<std::uint32_t>(_mm_cvtsi128_si32(cell));
    const auto y = static_cast<std::uint32_t>(_mm_cvtsi128_si32(_mm_shuffle_epi32(cell, _MM_SHUFFLE(1, 1, 1, 1))));
    const auto z = static_cast<std::uint32_t>(_mm_cvtsi128_si32(_mm_shuffle_epi32(cell, _MM_SHUFFLE(2, 2, 2, 2))));
    std::uint64_t code = _pdep_u64(x >> dx.dropped, dx.mask) | _pdep_u64(y >> dy.dropped, dy.mask) |
                         _pdep_u64(z >> dz.dropped, dz.mask);
    if constexpr (kSized) code |= std::uint64_t{size_class(simd_half_max(box), frame)} << frame.size.shift;
    codes[i] = code;
  }
}

}  // namespace

bool pdep_fast() {
  static const bool fast_vendor = !slow_pdep_vendor();
  return fast_vendor && cpu_has_bmi2();
}

__attribute__((target("bmi2"))) void morton63_pdep(const Aabb* boxes, std::uint64_t* codes, std::uint32_t n,
                                                   const MortonFrame& f) {
  if (f.size.bits == 0)
    pdep_loop<false>(boxes, codes, n, f);
  else
    pdep_loop<true>(boxes, codes, n, f);
}

}  // namespace hlbvh::core::detail
#endif
