#pragma once
/// \file
/// A value the optimiser cannot see through. Branch-free selects are written as bit masks,
/// (a & ~m) | (b & m), where the choice is a coin flip that a branch would mispredict. GCC
/// recognises such masks and compiles them back to branches; a mask passed through opaque()
/// is a value it knows nothing about, so the arithmetic stays as written.

namespace shaker::kernels {

/// v, unchanged: an empty asm that claims to modify it (no instruction is emitted).
template <class T>
inline T opaque(T v) {
  __asm__("" : "+r"(v));
  return v;
}

}  // namespace shaker::kernels
