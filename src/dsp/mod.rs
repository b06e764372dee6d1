//! Signal processing shared by bench recordings and simulated ones.

pub mod resample;
