//! What is done to each file of a monitored folder: the pluggable [`Processor`] (analysis only, or
//! analysis and diagnosis), the diagnosis summary it stores, and the named feature rows and order
//! lines the history keeps of each channel.

use super::alarms;

use crate::diagnose::Stated;
use crate::diagnose::{LibraryContext, Verdict};
use crate::dsp::order::OrderName;
use crate::error::Result;
use crate::features::{
    Analysis, BlockOptions, ChannelFeatures, FeatureId, FeatureOptions, GearMetric, Products,
    analyze_blocks_for,
};
use crate::identify::AxleModel;
use crate::ingest::{
    ChannelKind, ChannelMap, LayoutSource, ReadOptions, Recording, RecordingReader,
};
use crate::monitor::axles::{AxleRole, Job};

/// How the files of a monitored folder are read when they do not say everything themselves: one
/// channel map for the files that have no sidecar of their own (a bench writes every file alike),
/// a sample rate for CSV without a `time_s` column, and a stated speed and torque for recordings
/// without a tacho or a torque channel ([`Stated`]; a recording that measured its torque keeps
/// it, so one folder may hold both).
#[derive(Debug, Clone, Default)]
pub struct ReadPlan {
    /// Channel map for files without a sidecar; its serial and start time are not used (the
    /// monitor takes them per file).
    pub channel_map: Option<std::path::PathBuf>,
    /// Sample rate, Hz, for CSV without a `time_s` column.
    pub rate_hz: Option<f64>,
    /// Speed and torque for recordings without a tacho or a torque channel.
    pub stated: Stated,
}

impl ReadPlan {
    /// The reader options for `path`: its own sidecar wins over the plan's map.
    pub fn options_for(&self, path: &std::path::Path) -> ReadOptions {
        let own_sidecar = ChannelMap::sidecar_path_for(path).is_file();
        ReadOptions {
            channel_map: self.channel_map.clone().filter(|_| !own_sidecar),
            rate_hz: self.rate_hz,
        }
    }

    /// Reads `path` whole, with the stated torque added when it has no torque channel.
    ///
    /// # Errors
    /// The reader's errors.
    pub fn read(&self, path: &std::path::Path) -> Result<Recording> {
        let mut rec = crate::ingest::read_recording(path, &self.options_for(path))?;
        if rec.first_of_kind(ChannelKind::Torque).is_none() {
            self.stated.apply(&mut rec)?;
        }
        Ok(rec)
    }

    /// Opens `path` block by block, with the stated torque as a computed channel when it has
    /// no torque channel (the samples [`Self::read`] adds).
    ///
    /// # Errors
    /// The reader's errors.
    pub fn open(&self, path: &std::path::Path) -> Result<RecordingReader> {
        let mut reader = RecordingReader::open(path, &self.options_for(path))?;
        if !reader
            .info()
            .channels
            .iter()
            .any(|c| c.kind == ChannelKind::Torque)
        {
            self.stated.apply_to_reader(&mut reader)?;
        }
        Ok(reader)
    }

    /// `base` with the stated speed as the hint (a tacho, where there is one, measures it).
    pub fn feature_options(&self, base: FeatureOptions) -> FeatureOptions {
        self.stated.feature_options(base)
    }
}

/// The diagnosis summary the history stores (filled by the diagnosis, when one is plugged in).
#[derive(Debug, Clone, PartialEq)]
pub struct DiagnosisRow {
    /// Wear class `light`, `moderate` or `severe`; `None` when not resolvable.
    pub class: Option<String>,
    /// Backlash estimate, mm.
    pub backlash_mm: Option<f64>,
    /// Lower end of the backlash interval, mm.
    pub backlash_low_mm: Option<f64>,
    /// Upper end of the backlash interval, mm.
    pub backlash_high_mm: Option<f64>,
    /// Confidence of the class, 0..1.
    pub confidence: Option<f64>,
    /// Whether the recording could resolve the wear level at all.
    pub resolvable: bool,
    /// One-line summary (evidence, or which test phase would resolve it).
    pub summary: String,
    /// What the signatures were drawn from: [`DiagnosedAgainst::Population`] or the axle's own identified
    /// model; `None` when no diagnosis was made (not diagnosable, or a calibration recording).
    pub against: Option<DiagnosedAgainst>,
}

/// What a diagnosis was made against.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DiagnosedAgainst {
    /// Signatures drawn over the population of axles (no calibration of this axle).
    Population,
    /// Signatures drawn from the axle's own model, identified from its calibration recording.
    AxleModel,
}

impl DiagnosedAgainst {
    /// As stored in the history: `population`, `axle_model`.
    pub fn as_str(self) -> &'static str {
        match self {
            DiagnosedAgainst::Population => "population",
            DiagnosedAgainst::AxleModel => "axle_model",
        }
    }
}

impl DiagnosisRow {
    /// A few words for a log line: `moderate 0.120 mm (0.080–0.190)`, `unresolved: 0.050–1.000 mm`
    /// (the range the possible classes span) or `unresolved`, followed by `(own axle model)` when
    /// made against the axle's identified model; a calibration's or a not-diagnosed recording's
    /// summary (which says why).
    pub fn label(&self) -> String {
        let range = match (self.backlash_low_mm, self.backlash_high_mm) {
            (Some(lo), Some(hi)) => Some(format!("{lo:.3}–{hi:.3}")),
            _ => None,
        };
        let text = match (&self.class, self.backlash_mm, range) {
            (Some(c), Some(b), Some(r)) => format!("{c} {b:.3} mm ({r})"),
            (Some(c), _, _) => c.clone(),
            (None, _, Some(r)) => format!("unresolved: {r} mm"),
            (None, _, None) if self.against.is_none() => self.summary.clone(),
            (None, _, None) => "unresolved".into(),
        };
        match self.against {
            Some(DiagnosedAgainst::AxleModel) => format!("{text} (own axle model)"),
            _ => text,
        }
    }
}

/// What processing one recording produced.
#[derive(Debug, Clone)]
pub struct FileOutcome {
    /// The block-wise analysis (aggregate features, blocks, order spectra).
    pub analysis: Analysis,
    /// Where the channel layout came from (sidecar, map, or assumed).
    pub layout: LayoutSource,
    /// The diagnosis, when a diagnosing processor produced one.
    pub diagnosis: Option<DiagnosisRow>,
    /// The axle's model, when this was its first calibration recording and it was identified.
    pub identified_axle: Option<AxleModel>,
    /// What the reader noticed and read past (a serial that differs between sidecar and file,
    /// a channel without sensitivity), for the log.
    pub warnings: Vec<String>,
}

/// Turns one recording (a [`Job`]: its path, serial and place in the batch) into a
/// [`FileOutcome`].
pub type Processor = dyn Fn(&Job<'_>) -> Result<FileOutcome> + Send + Sync;

/// The analysis-only processor: reads the recording block by block (sidecar, `plan`'s map or
/// assumed layout) and analyses it; no diagnosis.
pub fn analysis_processor(
    opts: FeatureOptions,
    blocks: BlockOptions,
    plan: ReadPlan,
) -> Box<Processor> {
    let opts = plan.feature_options(opts);
    Box::new(move |job: &Job| {
        let (analysis, layout, warnings) = job.install(|| -> Result<_> {
            let mut reader = RecordingReader::open(job.path, &plan.options_for(job.path))?;
            let layout = reader.info().layout.clone();
            let warnings = reader.info().warnings.clone();
            let analysis = analyze_blocks_for(&mut reader, &opts, &blocks, Products::NoWelch)?;
            Ok((analysis, layout, warnings))
        })?;
        Ok(FileOutcome {
            analysis,
            layout,
            diagnosis: None,
            identified_axle: None,
            warnings,
        })
    })
}

/// The diagnosing processor: reads the recording, analyses it block-wise (`blocks`), cuts it into
/// regime segments and diagnoses it against its signature library (cached in `dopts.cache_dir`).
/// The first calibration recording of each serial (a run-up, [`crate::identify::is_calibration`])
/// is identified instead, and that serial's later recordings are diagnosed against the identified
/// model (see [`super::axles`]). A recording that can be analysed but not diagnosed (e.g. no
/// torque channel and none stated in `plan`) is stored with a diagnosis row that says why and
/// holds no numbers.
pub fn diagnosis_processor(
    ctx: std::sync::Arc<LibraryContext>,
    dopts: crate::diagnose::DiagnoseOptions,
    blocks: BlockOptions,
    plan: ReadPlan,
) -> Box<Processor> {
    Box::new(move |job: &Job| {
        // Said before the analysis, so later files of this axle wait as little as possible.
        let role = job.axle_role(crate::identify::is_calibration_file(&|| {
            plan.open(job.path)
        })?);
        // The reader's warnings from its header (the reads below are whole or block-wise).
        let warnings = plan.open(job.path)?.info().warnings.clone();
        // Only a recording to identify is held whole; the others are read block by block.
        let whole = match &role {
            AxleRole::Identify => Some(plan.read(job.path)?),
            AxleRole::DiagnoseAgainst(_) => None,
        };
        // The heavy part in the batch's pool; the board was asked above, on this thread.
        let (analysis, layout, row, identified_axle) = job.install(|| -> Result<_> {
            let fopts = plan.feature_options(ctx.feature_options());
            let (analysis, layout) = match &whole {
                Some(rec) => (
                    crate::features::analyze_recording_for(rec, &fopts, &blocks, Products::NoWelch)?,
                    rec.layout.clone(),
                ),
                None => {
                    let mut reader = plan.open(job.path)?;
                    let layout = reader.info().layout.clone();
                    let an = analyze_blocks_for(&mut reader, &fopts, &blocks, Products::NoWelch)?;
                    (an, layout)
                }
            };
            let (row, identified_axle) = match (role, &whole) {
                (AxleRole::Identify, Some(rec)) => {
                    let identified =
                        crate::identify::identify_cached(
                            rec,
                            &ctx,
                            &Default::default(),
                            dopts.cache_dir.as_deref(),
                        )
                        .map(|(mut m, _)| {
                            m.serial.get_or_insert_with(|| job.serial.to_string());
                            m
                        });
                    job.identified(identified.as_ref().ok().cloned());
                    match identified {
                        Ok(m) => (calibration_row(&m), Some(m)),
                        Err(e) => (
                            not_diagnosed(format!(
                                "not diagnosed: a calibration recording whose identification failed: {e}"
                            )),
                            None,
                        ),
                    }
                }
                (AxleRole::Identify, None) => (
                    not_diagnosed("not diagnosed: the calibration recording was not read".into()),
                    None,
                ),
                (AxleRole::DiagnoseAgainst(model), _) => {
                    let own;
                    let (c, against) = match &model {
                        Some(m) => {
                            let mut c = (*ctx).clone();
                            c.axle = Some((**m).clone());
                            own = c;
                            (&own, DiagnosedAgainst::AxleModel)
                        }
                        None => (&*ctx, DiagnosedAgainst::Population),
                    };
                    let diagnosis = crate::diagnose::measure_file_with(
                        &|| plan.open(job.path),
                        analysis.features.clone(),
                        &fopts,
                        &c.config,
                    )
                    .and_then(|m| crate::diagnose::diagnose_measured(job.path, &m, c, &dopts));
                    let row = match diagnosis {
                        Ok((d, _)) => diagnosis_row(&d.verdict, c, against),
                        Err(e) => not_diagnosed(format!("not diagnosed: {e}")),
                    };
                    (row, None)
                }
            };
            Ok((analysis, layout, row, identified_axle))
        })?;
        Ok(FileOutcome {
            analysis,
            layout,
            diagnosis: Some(row),
            identified_axle,
            warnings,
        })
    })
}

/// The stored row of a verdict made against `against`.
fn diagnosis_row(v: &Verdict, ctx: &LibraryContext, against: DiagnosedAgainst) -> DiagnosisRow {
    // Unresolved: the interval is the backlash range of the classes still possible (what the
    // recording can state), with no point estimate.
    let range = v.backlash_interval_mm.or_else(|| {
        let ranges = v
            .possible_classes
            .iter()
            .map(|c| ctx.wear.class_range_mm(*c));
        ranges.reduce(|a, b| (a.0.min(b.0), a.1.max(b.1)))
    });
    DiagnosisRow {
        class: v.class.map(|c| c.as_str().to_string()),
        backlash_mm: v.backlash_mm,
        backlash_low_mm: range.map(|i| i.0),
        backlash_high_mm: range.map(|i| i.1),
        confidence: v.confidence,
        resolvable: v.class.is_some(),
        summary: v.summary.clone(),
        against: Some(against),
    }
}

/// A row with no numbers, saying why.
fn not_diagnosed(summary: String) -> DiagnosisRow {
    DiagnosisRow {
        class: None,
        backlash_mm: None,
        backlash_low_mm: None,
        backlash_high_mm: None,
        confidence: None,
        resolvable: false,
        summary,
        against: None,
    }
}

/// The row of a calibration recording: which parameters its identification pinned.
fn calibration_row(m: &AxleModel) -> DiagnosisRow {
    let pinned: Vec<&str> = m
        .parameters
        .iter()
        .filter(|p| p.identified)
        .map(|p| p.name.as_str())
        .collect();
    not_diagnosed(format!(
        "calibration: axle {} identified ({} of {} parameters: {}); its later recordings \
         are diagnosed against this model",
        m.serial.as_deref().unwrap_or("?"),
        pinned.len(),
        m.parameters.len(),
        pinned.join(", ")
    ))
}

/// The named numbers of one channel's features, as stored in the `features` table, each under
/// its [`FeatureId::key`]: statistics (`rms`, `mean`, `peak`, `peak_to_peak`, `rms_ac`,
/// `crest_factor`, `skewness`, `kurtosis`), `envelope_pinion_1x`, order amplitudes by name
/// (`mesh_1x`, …; `above_nyquist` orders are left out) and `<order>_over_rms`, the pinion-shaft
/// gear metrics (`fm0`, `fm4`, `m6a`, `m8a`, `er`, `slf`, `na4`) and the gear-shaft ones
/// (`gear_shaft_fm0`, …), wavelet fractions `wavelet_band_<i>`, and for microphones `spl_db` (AC
/// RMS re 20 µPa). Undefined values are left out.
pub fn feature_rows(c: &ChannelFeatures) -> Vec<(String, f64)> {
    let row = |id: FeatureId| (id.key().into_owned(), id.value(c));
    let mut v: Vec<(String, Option<f64>)> = Vec::new();
    for id in [
        FeatureId::Rms,
        FeatureId::Mean,
        FeatureId::Peak,
        FeatureId::PeakToPeak,
        FeatureId::RmsAc,
        FeatureId::CrestFactor,
        FeatureId::Skewness,
        FeatureId::Kurtosis,
        FeatureId::EnvelopePinion1x,
    ] {
        v.push(row(id));
    }
    // The channel's own orders, in its order.
    for o in &c.orders {
        match o.name.parse::<OrderName>() {
            Ok(n) => {
                v.push(row(FeatureId::Order(n)));
                v.push(row(FeatureId::OrderOverRms(n)));
            }
            // Not one of the named orders (features built by hand): stored under its own name.
            Err(_) => {
                v.push((o.name.clone(), o.amplitude()));
                v.push((format!("{}_over_rms", o.name), o.amplitude_over_rms));
            }
        }
    }
    // Pinion shaft under the plain names, the gear shaft (TSA over gear revolutions) prefixed.
    for m in GearMetric::ALL {
        v.push(row(FeatureId::Gear(m)));
    }
    if c.gear_shaft.is_some() {
        for m in GearMetric::ALL {
            v.push(row(FeatureId::GearShaft(m)));
        }
    }
    for id in FeatureId::wavelet_bands() {
        v.push(row(id));
    }
    v.push(row(FeatureId::SplDb));
    v.into_iter()
        .filter_map(|(n, x)| x.filter(|x| x.is_finite()).map(|x| (n, x)))
        .collect()
}

/// Prominent order lines of each accelerometer and microphone (channel name, lines), up to the
/// highest order measurable at the recording's top speed (0.45 fs).
pub fn order_lines_of(
    a: &Analysis,
    opts: &alarms::OrderLineOptions,
) -> Vec<(String, Vec<alarms::OrderLine>)> {
    let f = &a.features;
    let top_hz = f.operating_point.speed_rpm_max / 60.0;
    let max_order = if top_hz > 0.0 {
        0.45 * f.sample_rate_hz / top_hz
    } else {
        0.0
    };
    a.order_spectra
        .iter()
        .filter(|s| {
            f.channel(&s.channel)
                .is_some_and(|c| matches!(c.kind, ChannelKind::Acceleration | ChannelKind::Sound))
        })
        .map(|s| {
            (
                s.channel.clone(),
                alarms::find_order_lines(&s.order, &s.amplitude, max_order, opts),
            )
        })
        .collect()
}
