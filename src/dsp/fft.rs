//! Per-thread FFT planners: a plan (and its twiddle factors) is made once per length and thread
//! and reused by every later spectrum, envelope and order analysis of that length.

use std::cell::RefCell;
use std::sync::Arc;

use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};
use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};

thread_local! {
    static REAL: RefCell<RealFftPlanner<f64>> = RefCell::new(RealFftPlanner::new());
    static COMPLEX: RefCell<FftPlanner<f64>> = RefCell::new(FftPlanner::new());
}

/// Forward real FFT of length `len` (cached per thread).
pub(crate) fn real_forward(len: usize) -> Arc<dyn RealToComplex<f64>> {
    REAL.with(|p| p.borrow_mut().plan_fft_forward(len))
}

/// Inverse real FFT of length `len` (cached per thread).
pub(crate) fn real_inverse(len: usize) -> Arc<dyn ComplexToReal<f64>> {
    REAL.with(|p| p.borrow_mut().plan_fft_inverse(len))
}

/// Inverse complex FFT of length `len` (cached per thread).
pub(crate) fn complex_inverse(len: usize) -> Arc<dyn Fft<f64>> {
    COMPLEX.with(|p| p.borrow_mut().plan_fft_inverse(len))
}

/// |c| as sqrt(re² + im²): FFT bins are far from overflow, so `hypot`'s scaling (several times
/// slower) buys nothing here; the result differs from `c.norm()` by at most an ulp or so.
#[inline]
pub(crate) fn mag(c: Complex<f64>) -> f64 {
    (c.re * c.re + c.im * c.im).sqrt()
}
