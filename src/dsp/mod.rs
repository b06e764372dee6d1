//! Signal processing shared by bench recordings and simulated signals: windows, spectra, Welch PSD,
//! statistics, envelope analysis, order tracking (at one speed and through a sweep), Campbell maps, TSA
//! on both shafts and wavelet packets.

pub mod campbell;
pub mod envelope;
mod fft;
pub(crate) mod filter;
pub mod mesh_family;
pub mod order;
pub mod order_cut;
pub mod resample;
pub mod spectrum;
pub mod stats;
pub mod tacho;
pub mod tsa;
pub mod tsa_gear;
pub(crate) mod validate;
pub mod wavelet;
pub mod wavelet_filters;
pub mod window;

pub use envelope::{Band, Hilbert, analytic_signal, bandpass_fft, envelope, envelope_spectrum};
pub use spectrum::{
    Detrend, Psd, Spectrum, SpectrumAnalyzer, SpectrumOptions, WelchOptions, amplitude_at,
    amplitude_spectrum, peak_near, welch_psd,
};
pub use stats::{Stats, kurtosis, rms, skewness};
pub use wavelet::{
    Dwt, Mode, Node, Order, Wavelet, WaveletPacket, band_edges_hz, dwt, dwt_coeff_len,
    dwt_max_level, frequency_paths, natural_paths, packet_energies, packet_energy_fractions,
};
pub use window::Window;
