//! Diagnosing a recording: measure → signature library (cached) → compare.

use std::path::Path;

use super::compare::compare;
use super::result::DiagnoseOptions;
use super::result::Diagnosis;
use crate::diagnose::{Library, LibraryContext, LibraryKey, Measured, library, measure};
use crate::error::Result;
use crate::ingest::Recording;

/// Diagnoses a recording: measure → library (cached) → compare.
///
/// # Errors
/// The measurement's, the library's and [`compare`]'s errors.
pub fn diagnose(
    rec: &Recording,
    ctx: &LibraryContext,
    opts: &DiagnoseOptions,
) -> Result<Diagnosis> {
    let measured = measure(rec, &ctx.feature_options(), &ctx.config)?;
    Ok(diagnose_measured(&rec.source, &measured, ctx, opts)?.0)
}

/// As [`diagnose`], for a recording already measured; also returns the library (for reports).
///
/// # Errors
/// As [`diagnose`].
pub fn diagnose_measured(
    source: &Path,
    measured: &Measured,
    ctx: &LibraryContext,
    opts: &DiagnoseOptions,
) -> Result<(Diagnosis, std::sync::Arc<Library>)> {
    let key = LibraryKey::for_recording(source, measured, ctx)?;
    let (lib, status) = library(ctx, &key, opts.cache_dir.as_deref(), &opts.progress)?;
    let d = compare(source, measured, &lib, ctx, status)?;
    Ok((d, lib))
}
