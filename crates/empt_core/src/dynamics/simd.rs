//! The AVX2/FMA kernels, and a portable fallback beside them with the same API.
//!
//! [`Fma`] is a token that the CPU runs the fused 4-wide kernels: on x86_64 it is detected at
//! run time (AVX2 and FMA), elsewhere the fallback never hands one out, so callers keep their
//! scalar paths and compute what they computed before. Every kernel takes the token, so a safe
//! call cannot reach an instruction the CPU lacks.
//!
//! The fallback computes the same sums in the same order with scalar fused multiply-adds
//! (`f64::mul_add`), so where both run their results are equal to the bit (tested below).

#[cfg(target_arch = "x86_64")]
pub(crate) use x86::{dense_product, dot_rows4, strided_product, Fma};

#[cfg(not(target_arch = "x86_64"))]
pub(crate) use portable::{dense_product, dot_rows4, strided_product, Fma};

/// The largest row count of [`dense_product`].
pub(crate) const MAX_ROWS: usize = 32;

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::MAX_ROWS;
    use std::arch::x86_64::{
        __m256d, _mm256_fmadd_pd, _mm256_loadu_pd, _mm256_set1_pd, _mm256_setzero_pd, _mm256_storeu_pd,
    };

    /// The CPU has AVX2 and FMA.
    #[derive(Debug, Clone, Copy)]
    pub(crate) struct Fma(());

    impl Fma {
        /// `Some` on a CPU with AVX2 and FMA (run-time detection, cached by std).
        #[must_use]
        pub(crate) fn detect() -> Option<Fma> {
            (std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma"))
                .then_some(Fma(()))
        }
    }

    /// `out = M x` for `M` column-major with `rows` rows (a multiple of 4, at most
    /// [`MAX_ROWS`]) and `x.len()` columns; `out` takes the first `out.len() <= rows` rows.
    /// Each row is a chain of fused multiply-adds over the columns in order, from zero.
    pub(crate) fn dense_product(_: Fma, rows: usize, m: &[f64], x: &[f64], out: &mut [f64]) {
        assert!(rows % 4 == 0 && rows <= MAX_ROWS && m.len() == rows * x.len() && out.len() <= rows);
        // SAFETY: the token exists only on a CPU with AVX2 and FMA; the lengths are asserted
        unsafe { block(m.as_ptr(), rows, rows, x, out) }
    }

    /// `out = M x` for `M` column-major with leading dimension `ld` (a multiple of 4: column `j`
    /// is `m[ld j .. ld (j + 1)]`) and `x.len()` columns; `out` takes the first `out.len() <= ld`
    /// rows. Blocks of up to [`MAX_ROWS`] rows, each row a chain of fused multiply-adds over the
    /// columns in order, from zero.
    pub(crate) fn strided_product(_: Fma, ld: usize, m: &[f64], x: &[f64], out: &mut [f64]) {
        assert!(ld % 4 == 0 && m.len() == ld * x.len() && out.len() <= ld);
        let n_out = out.len();
        for (b, chunk) in out.chunks_mut(MAX_ROWS).enumerate() {
            let r0 = b * MAX_ROWS;
            let rows = (ld - r0).min(MAX_ROWS).min((n_out - r0).div_ceil(4) * 4);
            // SAFETY: the token exists only on a CPU with AVX2 and FMA; rows r0 .. r0 + rows of
            // every column lie inside `m` (r0 + rows <= ld, asserted lengths)
            unsafe { block(m.as_ptr().add(r0), ld, rows, x, chunk) }
        }
    }

    /// The product of the `rows` rows (a multiple of 4, at most [`MAX_ROWS`]) from `p` of a
    /// column-major matrix with column stride `stride`.
    #[target_feature(enable = "avx2,fma")]
    unsafe fn block(p: *const f64, stride: usize, rows: usize, x: &[f64], out: &mut [f64]) {
        // SAFETY: as the callers assert
        unsafe {
            match rows {
                4 => product::<1>(p, stride, x, out),
                8 => product::<2>(p, stride, x, out),
                12 => product::<3>(p, stride, x, out),
                16 => product::<4>(p, stride, x, out),
                20 => product::<5>(p, stride, x, out),
                24 => product::<6>(p, stride, x, out),
                28 => product::<7>(p, stride, x, out),
                _ => product::<8>(p, stride, x, out),
            }
        }
    }

    /// The product with `V` 4-wide vectors per column (`rows = 4 V`, fixed at compile time), so
    /// the accumulators stay in registers: per column one broadcast and `V` fused multiply-adds.
    #[target_feature(enable = "avx2,fma")]
    unsafe fn product<const V: usize>(m: *const f64, stride: usize, x: &[f64], out: &mut [f64]) {
        debug_assert!(4 * V <= MAX_ROWS && out.len() <= 4 * V && 4 * V <= stride);
        let mut acc = [_mm256_setzero_pd(); V];
        let mut p = m;
        for &xj in x {
            let xv = _mm256_set1_pd(xj);
            for (v, a) in acc.iter_mut().enumerate() {
                // SAFETY: rows 4 v .. 4 v + 4 of column j start at m + stride j, inside the
                // matrix (the callers assert its length)
                *a = _mm256_fmadd_pd(unsafe { _mm256_loadu_pd(p.add(4 * v)) }, xv, *a);
            }
            p = unsafe { p.add(stride) };
        }
        let mut buf = [0.0f64; MAX_ROWS];
        for (v, a) in acc.iter().enumerate() {
            // SAFETY: 4 V <= MAX_ROWS
            unsafe { _mm256_storeu_pd(buf.as_mut_ptr().add(4 * v), *a) };
        }
        out.copy_from_slice(&buf[..out.len()]);
    }
    /// The dot products of four rows with `x` (each row at least `x.len()` long): per row four
    /// lanes of fused multiply-adds over the 4-blocks in order, from zero, the lanes summed as
    /// `(l0 + l1) + (l2 + l3)`, then the tail's products added one at a time. The four rows are
    /// four independent chains (a single dot product waits on its own sum).
    pub(crate) fn dot_rows4(_: Fma, rows: [&[f64]; 4], x: &[f64]) -> [f64; 4] {
        let n = x.len();
        assert!(rows.iter().all(|r| r.len() >= n));
        // SAFETY: the token exists only on a CPU with AVX2 and FMA; the lengths are asserted
        unsafe { dot_rows4_avx2(rows, x) }
    }

    #[target_feature(enable = "avx2,fma")]
    unsafe fn dot_rows4_avx2(rows: [&[f64]; 4], x: &[f64]) -> [f64; 4] {
        let n = x.len();
        let full = n - n % 4;
        let mut acc = [_mm256_setzero_pd(); 4];
        let mut k = 0;
        while k < full {
            // SAFETY: k + 4 <= n <= every row's length (asserted by the caller)
            let xv = unsafe { _mm256_loadu_pd(x.as_ptr().add(k)) };
            for (a, r) in acc.iter_mut().zip(&rows) {
                *a = _mm256_fmadd_pd(unsafe { _mm256_loadu_pd(r.as_ptr().add(k)) }, xv, *a);
            }
            k += 4;
        }
        let mut out = [0.0; 4];
        for ((o, a), r) in out.iter_mut().zip(&acc).zip(&rows) {
            let mut l = [0.0f64; 4];
            // SAFETY: four lanes into four f64
            unsafe { _mm256_storeu_pd(l.as_mut_ptr(), *a as __m256d) };
            let mut s = (l[0] + l[1]) + (l[2] + l[3]);
            for j in full..n {
                s = r[j].mul_add(x[j], s);
            }
            *o = s;
        }
        out
    }
}

/// The fallback: the same API and the same sums, one scalar fused multiply-add at a time.
#[cfg_attr(target_arch = "x86_64", allow(dead_code))]
mod portable {
    use super::MAX_ROWS;

    /// Never constructed by [`Fma::detect`] here: without the x86 kernels the callers keep their
    /// scalar paths. (The tests construct one to compare the two kernels.)
    #[derive(Debug, Clone, Copy)]
    pub(crate) struct Fma(pub(super) ());

    impl Fma {
        #[must_use]
        pub(crate) fn detect() -> Option<Fma> {
            None
        }
    }

    /// As the x86_64 `dense_product`: `out = M x`, each row a chain of fused multiply-adds over
    /// the columns in order, from zero.
    pub(crate) fn dense_product(fma: Fma, rows: usize, m: &[f64], x: &[f64], out: &mut [f64]) {
        assert!(rows % 4 == 0 && rows <= MAX_ROWS && m.len() == rows * x.len() && out.len() <= rows);
        strided_product(fma, rows, m, x, out);
    }
    /// As the x86_64 `strided_product`: `out = M x` for `M` column-major with leading dimension
    /// `ld`, each row a chain of fused multiply-adds over the columns in order, from zero.
    pub(crate) fn strided_product(_: Fma, ld: usize, m: &[f64], x: &[f64], out: &mut [f64]) {
        assert!(ld % 4 == 0 && m.len() == ld * x.len() && out.len() <= ld);
        out.fill(0.0);
        for (col, &xj) in m.chunks_exact(ld).zip(x) {
            for (o, &mij) in out.iter_mut().zip(col) {
                *o = mij.mul_add(xj, *o);
            }
        }
    }

    /// As the x86_64 `dot_rows4`, one scalar fused multiply-add at a time.
    pub(crate) fn dot_rows4(_: Fma, rows: [&[f64]; 4], x: &[f64]) -> [f64; 4] {
        let n = x.len();
        assert!(rows.iter().all(|r| r.len() >= n));
        let full = n - n % 4;
        let mut out = [0.0; 4];
        for (o, r) in out.iter_mut().zip(&rows) {
            let mut l = [0.0f64; 4];
            for (xc, rc) in x[..full].chunks_exact(4).zip(r[..full].chunks_exact(4)) {
                for j in 0..4 {
                    l[j] = rc[j].mul_add(xc[j], l[j]);
                }
            }
            let mut s = (l[0] + l[1]) + (l[2] + l[3]);
            for j in full..n {
                s = r[j].mul_add(x[j], s);
            }
            *o = s;
        }
        out
    }
}

#[cfg(all(test, target_arch = "x86_64"))]
mod tests {
    #[test]
    fn portable_product_equals_the_avx2_kernel_to_the_bit() {
        let Some(fma) = super::x86::Fma::detect() else { return };
        let token = super::portable::Fma(());
        for rows in (4..=super::MAX_ROWS).step_by(4) {
            let cols = 2 * rows - 3;
            let m: Vec<f64> = (0..rows * cols).map(|i| ((i * 7919) % 1013) as f64 / 97.0 - 5.0).collect();
            let x: Vec<f64> = (0..cols).map(|j| 1.0 / (j as f64 + 0.3)).collect();
            let (mut a, mut b) = (vec![0.0; rows - 1], vec![0.0; rows - 1]);
            super::x86::dense_product(fma, rows, &m, &x, &mut a);
            super::portable::dense_product(token, rows, &m, &x, &mut b);
            assert!(a.iter().zip(&b).all(|(p, q)| p.to_bits() == q.to_bits()), "rows {rows}");
        }
    }

    #[test]
    fn portable_strided_product_equals_the_avx2_kernel_to_the_bit_and_the_exact_sums() {
        let Some(fma) = super::x86::Fma::detect() else { return };
        let token = super::portable::Fma(());
        for (ld, rows) in [(4, 3), (36, 33), (36, 36), (68, 65), (32, 32), (40, 37)] {
            let cols = rows;
            // small integers: every sum is exact, whatever the order
            let m: Vec<f64> = (0..ld * cols).map(|i| ((i * 7) % 11) as f64 - 5.0).collect();
            let x: Vec<f64> = (0..cols).map(|j| ((j * 5) % 13) as f64 - 6.0).collect();
            let (mut a, mut b) = (vec![0.0; rows], vec![0.0; rows]);
            super::x86::strided_product(fma, ld, &m, &x, &mut a);
            super::portable::strided_product(token, ld, &m, &x, &mut b);
            for r in 0..rows {
                let exact: f64 = (0..cols).map(|j| m[j * ld + r] * x[j]).sum();
                assert_eq!(a[r], exact, "ld {ld} row {r}");
                assert_eq!(a[r].to_bits(), b[r].to_bits(), "ld {ld} row {r}");
            }
            let y: Vec<f64> = (0..cols).map(|j| 1.0 / (j as f64 + 0.3)).collect();
            super::x86::strided_product(fma, ld, &m, &y, &mut a);
            super::portable::strided_product(token, ld, &m, &y, &mut b);
            assert!(a.iter().zip(&b).all(|(p, q)| p.to_bits() == q.to_bits()), "ld {ld}");
        }
    }

    #[test]
    fn portable_row_dots_equal_the_avx2_kernel_to_the_bit_and_the_exact_sums() {
        let Some(fma) = super::x86::Fma::detect() else { return };
        let token = super::portable::Fma(());
        for n in [1, 3, 4, 7, 36, 45] {
            // small integers: every sum is exact, whatever the order
            let rows: Vec<Vec<f64>> =
                (0..4).map(|r| (0..n + r).map(|i| ((i * 7 + r * 3) % 11) as f64 - 5.0).collect()).collect();
            let x: Vec<f64> = (0..n).map(|j| ((j * 5) % 13) as f64 - 6.0).collect();
            let refs = [&rows[0][..], &rows[1][..], &rows[2][..], &rows[3][..]];
            let a = super::x86::dot_rows4(fma, refs, &x);
            let b = super::portable::dot_rows4(token, refs, &x);
            for r in 0..4 {
                let exact: f64 = rows[r].iter().zip(&x).map(|(p, q)| p * q).sum();
                assert_eq!(a[r], exact, "n {n} row {r}");
                assert_eq!(a[r].to_bits(), b[r].to_bits(), "n {n} row {r}");
            }
            // and on inexact values, the two kernels still agree to the bit
            let y: Vec<f64> = (0..n).map(|j| 1.0 / (j as f64 + 0.3)).collect();
            let (a, b) = (super::x86::dot_rows4(fma, refs, &y), super::portable::dot_rows4(token, refs, &y));
            assert!(a.iter().zip(&b).all(|(p, q)| p.to_bits() == q.to_bits()), "n {n}");
        }
    }
}
