// Run-time dispatch for the renderer's wide loops: the project builds for baseline x86-64
// (portable binaries, no -march), so the hot row loops are compiled three times — x86-64-v4
// (AVX-512), x86-64-v3 (AVX2 + FMA) and baseline — and the loader's ifunc resolver picks the
// widest the CPU has (GCC "target_clones", GCC manual §6.33.1 "Common Function Attributes").
#pragma once

// IMPASTO_NO_TARGET_CLONES builds one version for whatever -march the compiler is given (to
// test the AVX2 or baseline code on a CPU whose resolver would pick AVX-512).
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__) && \
    !defined(IMPASTO_NO_TARGET_CLONES)
#define IMPASTO_WIDE_LOOPS \
  __attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
#else
#define IMPASTO_WIDE_LOOPS
#endif

// Helpers of those loops must be inlined into each clone to be compiled for its target: an
// out-of-line helper is built once, for baseline x86-64, and shared by all three.
#if defined(__GNUC__)
#define IMPASTO_CLONE_INLINE __attribute__((always_inline)) inline
#else
#define IMPASTO_CLONE_INLINE inline
#endif
