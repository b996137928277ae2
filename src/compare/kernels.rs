//! The inner loops of FLIP's separable filters, where it spends most of its time: one
//! implementation per instruction set behind the [`Kernels`] trait. [`Portable`] loops are
//! written for LLVM's autovectoriser (and fuse multiply-adds only when inlined into a function
//! with the `fma` target feature); [`Avx512`] uses explicit 512-bit intrinsics.
//!
//! Both filter passes work on rows padded to a multiple of [`LANES`] floats.

/// Row padding, and pixels per register block of the portable horizontal filter.
pub(super) const LANES: usize = 32;

/// Output rows per vertical step: each input row loaded from the window serves all of them,
/// which divides the vertical pass's loads (its bottleneck before) by about this factor.
pub(super) const STEP_ROWS: usize = 4;

/// Pixels per register block of the portable vertical filter (`STEP_ROWS * VLANES` sums).
const VLANES: usize = 16;

/// The filter inner loops (and multiply-add) of one instruction set.
pub(super) trait Kernels: Copy {
    /// `a * b + c`, fused where the instruction set has FMA.
    fn madd(a: f32, b: f32, c: f32) -> f32;

    /// Horizontal filtering of one source row by `N` filters of the same length:
    /// `out[i][x] = sum_k taps[i][k] * src[x + k]` for `x < out[i].len()`, a multiple of
    /// [`LANES`]; `src` must hold `out.len() + taps.len() - 1` values.
    fn conv_h<const N: usize>(self, src: &[f32], taps: [&[f32]; N], out: [&mut [f32]; N]);

    /// Vertical filtering of `STEP_ROWS` output rows at once: for `m < STEP_ROWS` and
    /// `x < stride`, `out[m * stride + x] = sum over (plane, taps) of
    /// sum_k taps[k + STEP_ROWS - 1 - m] * buf[rows[k] + plane + x]`, where `rows` are the
    /// offsets in `buf` of the input rows the step needs and `taps` come from [`pad_taps`].
    fn conv_v(
        self,
        buf: &[f32],
        rows: &[usize],
        planes: &[(usize, &[f32])],
        stride: usize,
        out: &mut [f32],
    );
}

/// Taps with `STEP_ROWS - 1` zeros on both sides, so that every output row of a vertical step
/// can run over all the step's input rows without bounds cases.
pub(super) fn pad_taps(taps: &[f32]) -> Vec<f32> {
    let zeros = [0.0; STEP_ROWS - 1];
    zeros.iter().chain(taps).chain(&zeros).copied().collect()
}

/// Autovectorised loops; `FMA` only where the caller enabled the `fma` target feature.
#[derive(Debug, Clone, Copy)]
pub(super) struct Portable<const FMA: bool>;

impl<const FMA: bool> Kernels for Portable<FMA> {
    #[inline(always)]
    fn madd(a: f32, b: f32, c: f32) -> f32 {
        madd::<FMA>(a, b, c)
    }

    #[inline(always)]
    fn conv_h<const N: usize>(self, src: &[f32], taps: [&[f32]; N], out: [&mut [f32]; N]) {
        for (taps, out) in taps.into_iter().zip(out) {
            conv_h::<FMA>(src, taps, out)
        }
    }

    #[inline(always)]
    fn conv_v(
        self,
        buf: &[f32],
        rows: &[usize],
        planes: &[(usize, &[f32])],
        stride: usize,
        out: &mut [f32],
    ) {
        conv_v::<FMA>(buf, rows, planes, stride, out)
    }
}

#[inline(always)]
fn madd<const FMA: bool>(a: f32, b: f32, c: f32) -> f32 {
    // `mul_add` is one instruction only where FMA is enabled; elsewhere it would be a libm call.
    if FMA {
        a.mul_add(b, c)
    } else {
        a * b + c
    }
}

/// One filter of [`Kernels::conv_h`], `LANES` outputs at a time held in registers.
#[inline(always)]
fn conv_h<const FMA: bool>(src: &[f32], taps: &[f32], out: &mut [f32]) {
    for (c, o) in out.chunks_exact_mut(LANES).enumerate() {
        let base = c * LANES;
        let mut acc = [0.0f32; LANES];
        for (k, &t) in taps.iter().enumerate() {
            let s: &[f32; LANES] = src[base + k..base + k + LANES].try_into().unwrap();
            for (a, &v) in acc.iter_mut().zip(s) {
                *a = madd::<FMA>(t, v, *a);
            }
        }
        o.copy_from_slice(&acc);
    }
}

/// [`Kernels::conv_v`], `VLANES` pixels of all `STEP_ROWS` rows at a time.
#[inline(always)]
fn conv_v<const FMA: bool>(
    buf: &[f32],
    rows: &[usize],
    planes: &[(usize, &[f32])],
    stride: usize,
    out: &mut [f32],
) {
    for base in (0..stride).step_by(VLANES) {
        let mut acc = [[0.0f32; VLANES]; STEP_ROWS];
        for &(plane, taps) in planes {
            for (k, &row) in rows.iter().enumerate() {
                let at = row + plane + base;
                let s: &[f32; VLANES] = buf[at..at + VLANES].try_into().unwrap();
                let t: &[f32; STEP_ROWS] = taps[k..k + STEP_ROWS].try_into().unwrap();
                for (m, a) in acc.iter_mut().enumerate() {
                    let tm = t[STEP_ROWS - 1 - m];
                    for (x, &v) in a.iter_mut().zip(s) {
                        *x = madd::<FMA>(tm, v, *x);
                    }
                }
            }
        }
        for (m, a) in acc.iter().enumerate() {
            out[m * stride + base..m * stride + base + VLANES].copy_from_slice(a);
        }
    }
}

/// Proof that the CPU has AVX2 and FMA (only [`Avx2Fma::detect`] makes one), for the
/// [`Portable`] kernels compiled with those features.
#[cfg(target_arch = "x86_64")]
#[derive(Debug, Clone, Copy)]
pub(super) struct Avx2Fma(());

#[cfg(target_arch = "x86_64")]
impl Avx2Fma {
    pub(super) fn detect() -> Option<Avx2Fma> {
        use std::arch::is_x86_feature_detected as has;
        (has!("avx2") && has!("fma")).then_some(Avx2Fma(()))
    }
}

/// Explicit AVX-512 filters. LLVM keeps autovectorised code at 256 bits even where AVX-512 is
/// enabled, and the filters are FMA-bound, so 512-bit FMAs nearly halve their cost. The vertical
/// loads are from 64-byte aligned rows (see `flip::AlignedBuf`); the horizontal ones cannot be
/// aligned (every tap shifts them), so filters of one source share each load instead.
#[cfg(target_arch = "x86_64")]
mod avx512 {
    use std::arch::x86_64::*;

    use super::STEP_ROWS;

    /// Proof that the CPU has AVX-512F, AVX-512VL, AVX2 and FMA (only [`Avx512::detect`] makes one).
    #[derive(Debug, Clone, Copy)]
    pub(in crate::compare) struct Avx512(());

    impl Avx512 {
        pub(in crate::compare) fn detect() -> Option<Avx512> {
            use std::arch::is_x86_feature_detected as has;
            (has!("avx512f") && has!("avx512vl") && has!("avx2") && has!("fma"))
                .then_some(Avx512(()))
        }
    }

    impl super::Kernels for Avx512 {
        #[inline(always)]
        fn madd(a: f32, b: f32, c: f32) -> f32 {
            // A single instruction: only ever inlined into code with the `fma` feature on.
            a.mul_add(b, c)
        }
        #[inline(always)]
        fn conv_h<const N: usize>(self, src: &[f32], taps: [&[f32]; N], out: [&mut [f32]; N]) {
            // SAFETY: `self` exists, so the CPU has AVX-512F.
            unsafe {
                if N == 1 {
                    conv_h(src, taps[0], out.into_iter().next().unwrap())
                } else {
                    conv_h_shared(src, taps, out)
                }
            }
        }
        #[inline(always)]
        fn conv_v(
            self,
            buf: &[f32],
            rows: &[usize],
            planes: &[(usize, &[f32])],
            stride: usize,
            out: &mut [f32],
        ) {
            // SAFETY: `self` exists, so the CPU has AVX-512F.
            unsafe { conv_v(buf, rows, planes, stride, out) }
        }
    }

    /// One filter of [`Kernels::conv_h`](super::Kernels::conv_h): 64 outputs at a time (then
    /// 32), even and odd taps in separate sums, so 8 independent FMA chains hide the latency.
    #[target_feature(enable = "avx512f")]
    fn conv_h(src: &[f32], taps: &[f32], out: &mut [f32]) {
        let n = out.len();
        // Every load below reads within src[x .. x + G * 16 + taps.len() - 1], x + G * 16 <= n.
        assert!(n.is_multiple_of(32) && src.len() + 1 >= n + taps.len());
        let mut x = 0;
        while x + 64 <= n {
            conv_h_block::<4>(&src[x..], taps, &mut out[x..x + 64]);
            x += 64;
        }
        if x < n {
            conv_h_block::<2>(&src[x..], taps, &mut out[x..x + 32]);
        }
    }

    #[target_feature(enable = "avx512f")]
    #[inline]
    fn conv_h_block<const G: usize>(src: &[f32], taps: &[f32], out: &mut [f32]) {
        assert!(out.len() == 16 * G && src.len() + 1 >= 16 * G + taps.len());
        let s = src.as_ptr();
        let mut even = [_mm512_setzero_ps(); G];
        let mut odd = [_mm512_setzero_ps(); G];
        let mut pairs = taps.chunks_exact(2);
        let mut k = 0;
        for pair in &mut pairs {
            let (t0, t1) = (_mm512_set1_ps(pair[0]), _mm512_set1_ps(pair[1]));
            for g in 0..G {
                // SAFETY: k + 1 + 16 g + 16 <= taps.len() + 16 G - 1 <= src.len().
                unsafe {
                    even[g] = _mm512_fmadd_ps(t0, _mm512_loadu_ps(s.add(k + 16 * g)), even[g]);
                    odd[g] = _mm512_fmadd_ps(t1, _mm512_loadu_ps(s.add(k + 1 + 16 * g)), odd[g]);
                }
            }
            k += 2;
        }
        if let [t] = pairs.remainder() {
            let t = _mm512_set1_ps(*t);
            for (g, e) in even.iter_mut().enumerate() {
                // SAFETY: as above, k = taps.len() - 1.
                *e = _mm512_fmadd_ps(t, unsafe { _mm512_loadu_ps(s.add(k + 16 * g)) }, *e);
            }
        }
        for g in 0..G {
            // SAFETY: 16 g + 16 <= out.len().
            unsafe {
                _mm512_storeu_ps(out.as_mut_ptr().add(16 * g), _mm512_add_ps(even[g], odd[g]))
            };
        }
    }

    /// [`Kernels::conv_h`](super::Kernels::conv_h) for `N > 1` filters: each (unaligned, so
    /// cache-line splitting) load feeds `N` FMAs. 32 outputs at a time, `2N` sums.
    #[target_feature(enable = "avx512f")]
    fn conv_h_shared<const N: usize>(src: &[f32], taps: [&[f32]; N], mut out: [&mut [f32]; N]) {
        let (n, len) = (out[0].len(), taps[0].len());
        assert!(n.is_multiple_of(32) && src.len() + 1 >= n + len);
        assert!(taps.iter().all(|t| t.len() == len) && out.iter().all(|o| o.len() == n));
        let s = src.as_ptr();
        for x in (0..n).step_by(32) {
            let mut acc = [[_mm512_setzero_ps(); 2]; N];
            for k in 0..len {
                // SAFETY: x + k + 32 <= n + len - 1 <= src.len().
                let (v0, v1) = unsafe {
                    (
                        _mm512_loadu_ps(s.add(x + k)),
                        _mm512_loadu_ps(s.add(x + k + 16)),
                    )
                };
                for (a, t) in acc.iter_mut().zip(&taps) {
                    let t = _mm512_set1_ps(t[k]);
                    a[0] = _mm512_fmadd_ps(t, v0, a[0]);
                    a[1] = _mm512_fmadd_ps(t, v1, a[1]);
                }
            }
            for (a, o) in acc.iter().zip(out.iter_mut()) {
                // SAFETY: x + 32 <= n = o.len().
                unsafe {
                    _mm512_storeu_ps(o.as_mut_ptr().add(x), a[0]);
                    _mm512_storeu_ps(o.as_mut_ptr().add(x + 16), a[1]);
                }
            }
        }
    }

    /// [`Kernels::conv_v`](super::Kernels::conv_v): 64 pixels (then 32) of all `STEP_ROWS`
    /// rows at a time, so each loaded vector feeds 4 FMAs and 16 sums hide the FMA latency.
    #[target_feature(enable = "avx512f")]
    fn conv_v(
        buf: &[f32],
        rows: &[usize],
        planes: &[(usize, &[f32])],
        stride: usize,
        out: &mut [f32],
    ) {
        assert!(stride.is_multiple_of(32) && out.len() >= STEP_ROWS * stride);
        for &(plane, taps) in planes {
            assert!(taps.len() + 1 >= rows.len() + STEP_ROWS);
            for &row in rows {
                assert!(row + plane + stride <= buf.len());
            }
        }
        let mut x = 0;
        while x + 64 <= stride {
            conv_v_block::<4>(buf, rows, planes, stride, x, out);
            x += 64;
        }
        if x < stride {
            conv_v_block::<2>(buf, rows, planes, stride, x, out);
        }
    }

    /// Columns `x .. x + 16 G` of [`conv_v`]; bounds are checked by the caller.
    #[target_feature(enable = "avx512f")]
    #[inline]
    fn conv_v_block<const G: usize>(
        buf: &[f32],
        rows: &[usize],
        planes: &[(usize, &[f32])],
        stride: usize,
        x: usize,
        out: &mut [f32],
    ) {
        const _: () = assert!(STEP_ROWS == 4);
        let (b, o) = (buf.as_ptr(), out.as_mut_ptr());
        let mut acc = [[_mm512_setzero_ps(); G]; STEP_ROWS];
        for &(plane, taps) in planes {
            for (k, &row) in rows.iter().enumerate() {
                let mut v = [_mm512_setzero_ps(); G];
                for (g, v) in v.iter_mut().enumerate() {
                    // SAFETY: row + plane + stride <= buf.len() and x + 16 G <= stride.
                    *v = unsafe { _mm512_loadu_ps(b.add(row + plane + x + 16 * g)) };
                }
                for (m, a) in acc.iter_mut().enumerate() {
                    let t = _mm512_set1_ps(taps[k + STEP_ROWS - 1 - m]);
                    for g in 0..G {
                        a[g] = _mm512_fmadd_ps(t, v[g], a[g]);
                    }
                }
            }
        }
        for (m, a) in acc.iter().enumerate() {
            for (g, a) in a.iter().enumerate() {
                // SAFETY: m * stride + x + 16 G <= STEP_ROWS * stride <= out.len().
                unsafe { _mm512_storeu_ps(o.add(m * stride + x + 16 * g), *a) };
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
pub(super) use avx512::Avx512;
