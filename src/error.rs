//! The crate's one error type, [`Error`], with one enum per layer under it: every variant names
//! what went wrong, where, and the expected vs actual value, so a message alone is enough to fix
//! the input.
//!
//! | enum | layer |
//! |---|---|
//! | [`Error`] | I/O, arguments out of range, too-short inputs, plots, serialization; wraps the rest |
//! | [`ModelError`] | the gear model: model files, parameters, the integrator |
//! | [`BenchError`] | the virtual bench: housing files, synthesis rates, data-set specs |
//! | [`IngestError`] | recordings and channel maps |
//! | [`DspError`] | signal processing: spectra, wavelets, tacho, order tracking, TSA |
//! | [`FeatureError`] | a recording's features: speed source, channel and block context |
//! | [`DiagnoseError`] | signature libraries and diagnosis |
//! | [`MonitorError`] | the monitor's history |
//!
//! A layer's enum converts into [`Error`] (`?` works across layers) and prints the same message;
//! match a layer's errors as `Error::Ingest(IngestError::Truncated { .. })`.

use std::path::PathBuf;

/// Everything that can go wrong in axlediag's library code.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be opened, read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file involved.
        path: PathBuf,
        /// The operating-system error.
        #[source]
        source: std::io::Error,
    },

    /// A path that must be a regular file (a recording, a sidecar) is something else: reading a
    /// FIFO would block, a directory or a link loop would fail later with a vaguer message.
    #[error("{}: the {what} is {found}, expected a regular file", path.display())]
    NotRegularFile {
        /// The path.
        path: PathBuf,
        /// The file's role, e.g. `recording` or `sidecar channel map`.
        what: String,
        /// What is there, e.g. `a directory`, `a FIFO (named pipe)`.
        found: String,
    },

    /// An argument (CLI flag or API parameter) is outside its allowed range.
    #[error("invalid {name} = {value}: expected {allowed}")]
    InvalidArgument {
        /// Name of the argument, as the user wrote it (e.g. `--speed-rpm`).
        name: String,
        /// The value given.
        value: String,
        /// What is allowed.
        allowed: String,
    },

    /// An input is too short for the requested analysis.
    #[error("{what}: need at least {needed}, got {got}")]
    TooShort {
        /// What is too short, with its unit (e.g. `Poincaré points after transient`).
        what: String,
        /// The minimum needed.
        needed: usize,
        /// What was there.
        got: usize,
    },

    /// A plot could not be drawn or encoded.
    #[error("{}: plotting failed: {detail}", path.display())]
    Plot {
        /// The plot file.
        path: PathBuf,
        /// The backend's message.
        detail: String,
    },

    /// A JSON or CSV output could not be serialized.
    #[error("{}: could not write {what}: {detail}", path.display())]
    Serialize {
        /// The output file.
        path: PathBuf,
        /// What was being written.
        what: String,
        /// The serializer's message.
        detail: String,
    },

    /// An error of the gear model: model files, parameters, the integrator.
    #[error(transparent)]
    Model(#[from] ModelError),

    /// An error of the virtual bench: housing files, synthesis rates, data-set specs.
    #[error(transparent)]
    Bench(#[from] BenchError),

    /// An error of reading recordings and channel maps.
    #[error(transparent)]
    Ingest(#[from] IngestError),

    /// An error of signal processing: spectra, wavelets, tacho, order tracking, TSA.
    #[error(transparent)]
    Dsp(#[from] DspError),

    /// An error of a recording's features: speed source, channel and block context.
    #[error(transparent)]
    Features(#[from] FeatureError),

    /// An error of signature libraries and diagnosis.
    #[error(transparent)]
    Diagnose(#[from] DiagnoseError),

    /// An error of the monitor's history.
    #[error(transparent)]
    Monitor(#[from] MonitorError),
}

/// Errors of the gear model: model files, parameters, the integrator.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// A model file could not be parsed as TOML or has an unknown key.
    #[error("{}: {detail}", path.display())]
    ModelSyntax {
        /// The model file.
        path: PathBuf,
        /// The parser's message (names the key and line).
        detail: String,
    },

    /// A model parameter is outside its physical range.
    #[error("{}: {key} = {value} is out of range: expected {allowed}", path.display())]
    ModelParam {
        /// The model file (or `<overrides>` for values set on the command line).
        path: PathBuf,
        /// The TOML key, dotted (e.g. `inertia.j_pinion_kg_m2`).
        key: String,
        /// The value found.
        value: String,
        /// The allowed range, with units.
        allowed: String,
    },

    /// The requested fixed integration step is outside RK4's stability region for this model.
    #[error(
        "{}: integrator.step_us = {} µs is unstable for RK4 at the mesh natural frequency \
         {natural_hz:.0} Hz (stiffest point): expected a step ≤ {max_stable_us:.1} µs \
         (default 5 µs)",
        path.display(), fmt_num(*step_us)
    )]
    UnstableStep {
        /// The model file (or `<overrides>` for a step set on the command line or in code).
        path: PathBuf,
        /// The requested step, µs.
        step_us: f64,
        /// The largest stable step for this model, µs.
        max_stable_us: f64,
        /// The mesh natural frequency at peak stiffness, Hz.
        natural_hz: f64,
    },

    /// A recorded run would take more integration steps than [`crate::model::stream::MAX_RECORDED_STEPS`].
    #[error(
        "a run of {} s at a {} µs step takes {steps} steps: expected at most {max_steps} \
         (shorten the duration or lengthen the step)",
        fmt_num(*duration_s), fmt_num(*step_us)
    )]
    TooManySteps {
        /// Requested duration, s.
        duration_s: f64,
        /// Integration step, µs.
        step_us: f64,
        /// Steps the run would take (duration / step).
        steps: u64,
        /// The limit.
        max_steps: u64,
    },

    /// The integration produced a non-finite or runaway state.
    #[error("integration diverged at t = {t_s:.6} s: {detail}")]
    Diverged {
        /// Simulated time of the failure, s.
        t_s: f64,
        /// What was seen (which state, which value).
        detail: String,
    },
}

/// Errors of the virtual bench: housing files, synthesis rates, data-set specs.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// A housing file's sensors do not match the paper bench layout.
    #[error("{}: {what}: expected {expected}, got {got}", path.display())]
    HousingLayout {
        /// The housing file.
        path: PathBuf,
        /// What was compared (e.g. `accelerometer names`).
        what: String,
        /// The paper bench layout's names, in order.
        expected: String,
        /// The file's names, in order.
        got: String,
    },

    /// A data-set spec file (`data/dataset.toml`) is malformed or has a bad entry.
    #[error("{}: {key}: {detail}", path.display())]
    DatasetSpec {
        /// The spec file.
        path: PathBuf,
        /// The key or entry (e.g. `recording[3].file`).
        key: String,
        /// What is wrong, with the value.
        detail: String,
    },
}

/// Errors of reading recordings and channel maps.
#[derive(Debug, thiserror::Error)]
pub enum IngestError {
    /// A WAV file is structurally malformed (detail says how).
    #[error("{}: malformed WAV file: {detail}", path.display())]
    WavFormat {
        /// The WAV file.
        path: PathBuf,
        /// What is wrong.
        detail: String,
    },

    /// A WAV file ends before its header (RIFF, fmt or data chunk header) is complete.
    #[error(
        "{}: WAV header truncated: the file is {file_bytes} bytes long and ends inside the {missing}, \
         which needs {needed_bytes} bytes",
        path.display()
    )]
    WavHeaderTruncated {
        /// The WAV file.
        path: PathBuf,
        /// File length in bytes.
        file_bytes: u64,
        /// File length the cut-off header part needs, in bytes.
        needed_bytes: u64,
        /// The header part that is cut off, e.g. `fmt chunk`.
        missing: String,
    },

    /// The WAV sample format is not one of 16/24/32-bit integer PCM or 32-bit float.
    #[error(
        "{}: unsupported WAV sample format {bits}-bit {format}; supported: 16-, 24-, 32-bit integer PCM and 32-bit IEEE float",
        path.display()
    )]
    UnsupportedSampleFormat {
        /// The WAV file.
        path: PathBuf,
        /// Bits per sample found in the header.
        bits: u16,
        /// Sample encoding found in the header (e.g. `integer PCM`, `IEEE float`).
        format: String,
    },

    /// The file holds fewer sample frames than its header promises.
    #[error(
        "{}: truncated: header promises {expected_frames} frames but the file holds {actual_frames}",
        path.display()
    )]
    Truncated {
        /// The recording file.
        path: PathBuf,
        /// Frames (samples per channel) announced by the header.
        expected_frames: u64,
        /// Complete frames actually present.
        actual_frames: u64,
    },

    /// The file declares zero channels.
    #[error("{}: the file declares 0 channels, expected at least 1", path.display())]
    ZeroChannels {
        /// The recording file.
        path: PathBuf,
    },

    /// The file declares a sample rate of 0 Hz.
    #[error("{}: the file declares a sample rate of 0 Hz, expected > 0", path.display())]
    ZeroSampleRate {
        /// The recording file.
        path: PathBuf,
    },

    /// A sample is NaN or infinite.
    #[error(
        "{}: channel `{channel}` sample {index} is {value}, expected a finite number",
        path.display()
    )]
    NonFiniteSample {
        /// The recording file.
        path: PathBuf,
        /// Channel name (or `time_s`).
        channel: String,
        /// Zero-based frame index within the channel.
        index: u64,
        /// The offending value.
        value: f64,
    },

    /// A `.csv.gz` inflates to more than [`crate::ingest::csv::gzip_limit_bytes`] of its size.
    #[error(
        "{}: decompressed data passes the limit of {limit_bytes} bytes ({} MiB + {}× the compressed size): refused after {read_bytes} bytes read",
        path.display(),
        crate::ingest::csv::GZIP_ALLOWANCE_BYTES >> 20,
        crate::ingest::csv::GZIP_MAX_RATIO
    )]
    DecompressedTooLarge {
        /// The compressed file.
        path: PathBuf,
        /// What it may inflate to, bytes.
        limit_bytes: u64,
        /// What was inflated when it was refused, bytes.
        read_bytes: u64,
    },

    /// The CSV reader failed on a line (bad UTF-8, quoting, empty file, …).
    #[error("{}: line {line}: {detail}", path.display())]
    CsvFormat {
        /// The CSV file.
        path: PathBuf,
        /// One-based line number.
        line: u64,
        /// What is wrong.
        detail: String,
    },

    /// A CSV row has a different number of fields than the header.
    #[error(
        "{}: line {line} has {actual_fields} fields, expected {expected_fields} as in the header",
        path.display()
    )]
    CsvRagged {
        /// The CSV file.
        path: PathBuf,
        /// One-based line number.
        line: u64,
        /// Field count of the header.
        expected_fields: usize,
        /// Field count of this row.
        actual_fields: usize,
    },

    /// A CSV cell is not a number.
    #[error(
        "{}: line {line}, column `{column}`: `{value}` is not a number",
        path.display()
    )]
    CsvNonNumeric {
        /// The CSV file.
        path: PathBuf,
        /// One-based line number.
        line: u64,
        /// Header name of the column.
        column: String,
        /// The cell text.
        value: String,
    },

    /// The `time_s` column does not advance by a constant step.
    #[error(
        "{}: line {line}, column `time_s`: time step is {} s, expected {} s (uniform sampling within 1e-6 relative)",
        path.display(), fmt_num(*actual_dt_s), fmt_num(*expected_dt_s)
    )]
    NonUniformTime {
        /// The CSV file.
        path: PathBuf,
        /// One-based line number of the row that ends the bad step.
        line: u64,
        /// The file's sampling step (median of the first steps), in s.
        expected_dt_s: f64,
        /// The step found at this line, in s.
        actual_dt_s: f64,
    },

    /// A channel map (sidecar or `--channels`) is invalid, or a map is needed and none was found.
    #[error("{}: channel map key `{key}`: {detail}", path.display())]
    ChannelMap {
        /// The map file (or the recording, when no map was found).
        path: PathBuf,
        /// The offending key, e.g. `channel[2].kind`.
        key: String,
        /// What is wrong, with the expected and actual value.
        detail: String,
    },

    /// The channel map names a channel that the CSV header lacks.
    #[error(
        "{}: the channel map names channel `{channel}`, which the file lacks; available: {available}",
        path.display()
    )]
    MapChannelMissing {
        /// The recording file.
        path: PathBuf,
        /// The channel named by the map.
        channel: String,
        /// The file's channel names, comma separated.
        available: String,
    },

    /// The channel map and the file disagree on the number of channels.
    #[error(
        "{}: the channel map lists {expected} channels but the file has {actual}",
        path.display()
    )]
    ChannelCountMismatch {
        /// The recording file.
        path: PathBuf,
        /// Channels in the map.
        expected: usize,
        /// Channels in the file.
        actual: usize,
    },

    /// Two channels share one name (in a map or a CSV header).
    #[error(
        "{}: channel name `{name}` appears more than once, expected unique names",
        path.display()
    )]
    DuplicateChannel {
        /// The map or recording file.
        path: PathBuf,
        /// The repeated name.
        name: String,
    },

    /// The file is larger than the format allows.
    #[error(
        "{}: file is {bytes} bytes, larger than the {limit_bytes}-byte limit of the format",
        path.display()
    )]
    FileTooLarge {
        /// The recording file.
        path: PathBuf,
        /// File length in bytes.
        bytes: u64,
        /// The limit in bytes.
        limit_bytes: u64,
    },

    /// A CSV without a `time_s` column was given no sample rate.
    #[error(
        "{}: no `time_s` column and no sample rate: pass --rate-hz <Hz> or set `sample_rate_hz` in the channel map",
        path.display()
    )]
    MissingSampleRate {
        /// The CSV file.
        path: PathBuf,
    },

    /// Two sources of the sample rate disagree (file header or time column, map, option).
    #[error(
        "{}: sample rate {} Hz from {actual_source}, but {} Hz from {expected_source}; \
         the two must agree within {} relative",
        path.display(), fmt_num(*actual_hz), fmt_num(*expected_hz), fmt_num(*rel_tol)
    )]
    SampleRateMismatch {
        /// The recording file.
        path: PathBuf,
        /// Rate given by the map or the option, in Hz.
        expected_hz: f64,
        /// Where `expected_hz` comes from, e.g. `the rate option (rate_hz)` or `the channel map x.toml`.
        expected_source: String,
        /// Rate found in the file (or the map, against the option), in Hz.
        actual_hz: f64,
        /// Where `actual_hz` comes from, e.g. `the time_s column (median step)`.
        actual_source: String,
        /// The relative tolerance applied.
        rel_tol: f64,
    },

    /// A recording's sample rate is outside what a bench recording can have.
    #[error(
        "{}: sample rate {} Hz from {source_of_rate} is outside the plausible range \
         {min_hz} Hz … {max_hz} Hz of a bench recording",
        path.display(), fmt_num(*rate_hz)
    )]
    SampleRateOutOfRange {
        /// The recording file.
        path: PathBuf,
        /// The rate found, Hz.
        rate_hz: f64,
        /// Where it comes from, e.g. `the WAV header`.
        source_of_rate: String,
        /// Lowest rate accepted, Hz.
        min_hz: f64,
        /// Highest rate accepted, Hz.
        max_hz: f64,
    },

    /// A TDMS file breaks NI's published structure (lead-in, metadata, raw data index).
    #[error(
        "{}: malformed TDMS file: segment {segment} at byte {offset}: {what}: expected {expected}, found {actual}",
        path.display()
    )]
    TdmsFormat {
        /// The TDMS file.
        path: PathBuf,
        /// Zero-based segment index.
        segment: usize,
        /// Byte offset in the file of the faulty field.
        offset: u64,
        /// The field, e.g. `lead-in tag` or `raw data index of /'bench'/'acc'`.
        what: String,
        /// What the format allows there.
        expected: String,
        /// What the file holds.
        actual: String,
    },

    /// A TDMS file ends inside a segment.
    #[error(
        "{}: TDMS file truncated: the file is {file_bytes} bytes long and ends inside the {part} of segment {segment}, which needs {needed_bytes} bytes",
        path.display()
    )]
    TdmsTruncated {
        /// The TDMS file.
        path: PathBuf,
        /// Zero-based segment index.
        segment: usize,
        /// The part cut off: `lead-in`, `metadata` or `raw data`.
        part: String,
        /// File length the segment needs, bytes.
        needed_bytes: u64,
        /// File length, bytes.
        file_bytes: u64,
    },

    /// A TDMS feature this reader does not implement (big-endian data, DAQmx raw data, a data
    /// type that is not an integer or a float).
    #[error(
        "{}: TDMS segment {segment}, object {object}: {feature} is not supported; supported: little-endian segments, \
         standard (not DAQmx) raw data of types i8..i64, u8..u64, f32, f64",
        path.display()
    )]
    TdmsUnsupported {
        /// The TDMS file.
        path: PathBuf,
        /// Zero-based segment index.
        segment: usize,
        /// Object path (`/'group'/'channel'`), or `(segment)` for a segment-wide flag.
        object: String,
        /// What is not supported, e.g. `DAQmx raw data (format changing scaler)`.
        feature: String,
    },

    /// A universal file (UFF) breaks the dataset 58 layout.
    #[error(
        "{}: malformed universal file: dataset {dataset} (line {line}): {what}: expected {expected}, found {actual}",
        path.display()
    )]
    UffFormat {
        /// The universal file.
        path: PathBuf,
        /// One-based index of the dataset among the file's datasets.
        dataset: usize,
        /// One-based line number (for binary data: the line where the data begin).
        line: u64,
        /// The field, e.g. `record 7 field 2 (number of values)`.
        what: String,
        /// What the format allows there.
        expected: String,
        /// What the file holds.
        actual: String,
    },

    /// A universal file holds no dataset 58 of the kind asked for.
    #[error(
        "{}: no dataset 58 with function type {function_type} ({what}) in the file; found: {found}",
        path.display()
    )]
    UffNoDataset {
        /// The universal file.
        path: PathBuf,
        /// The function type looked for (1 time response, 12 spectrum).
        function_type: u32,
        /// The function type's name.
        what: String,
        /// The datasets found, e.g. `2 × 58 type 4, 1 × 151`.
        found: String,
    },

    /// An MDF4 file breaks the ASAM MDF 4 block layout (identification, block headers, links,
    /// channel and conversion parameters, data blocks).
    #[error(
        "{}: malformed MDF4 file: {block} block at byte {offset}: {what}: expected {expected}, found {actual}",
        path.display()
    )]
    Mdf4Format {
        /// The MDF4 file.
        path: PathBuf,
        /// The block by the id the layout expects there (e.g. `##CN`), or the file part
        /// (`identification`).
        block: &'static str,
        /// Byte offset in the file where the block starts.
        offset: u64,
        /// The field, e.g. `block id` or `cn_data_type of channel `acc``.
        what: String,
        /// What the format allows there.
        expected: String,
        /// What the file holds.
        actual: String,
    },

    /// An MDF4 block, or the data it points to, lies past the end of the file.
    #[error(
        "{}: MDF4 file truncated: the file is {file_bytes} bytes long, but the {block} at byte {offset} needs {needed_bytes} bytes",
        path.display()
    )]
    Mdf4Truncated {
        /// The MDF4 file.
        path: PathBuf,
        /// What lies past the end, e.g. `##DT block of channel group 0` or `##CN block linked from ##CG`.
        block: String,
        /// Byte offset in the file where it starts.
        offset: u64,
        /// File length it needs, bytes.
        needed_bytes: u64,
        /// File length, bytes.
        file_bytes: u64,
    },

    /// An MDF4 feature this reader does not implement.
    #[error(
        "{}: MDF4 {object}: {feature} is not supported; supported: finalized MDF 4.x files, sorted and unsorted \
         data in DT, DL, HL and DZ (deflate, transposed deflate) blocks, integers of 1..64 bits and IEEE floats \
         of 16, 32, 64 bits in either byte order, identity, linear, rational and tabular conversions",
        path.display()
    )]
    Mdf4Unsupported {
        /// The MDF4 file.
        path: PathBuf,
        /// What carries the feature, e.g. `channel `acc` (group 0)` or `file`.
        object: String,
        /// What is not supported, e.g. `algebraic conversion (cc_type 3)`.
        feature: String,
    },

    /// The time master of an MDF4 channel group does not advance by a constant step.
    #[error(
        "{}: channel group {group}: time master `{master}` steps by {} s before sample {index}, expected {} s \
         (uniform sampling within 1e-6 relative and the master's resolution)",
        path.display(), sig12(*actual_dt_s), sig12(*expected_dt_s)
    )]
    Mdf4TimeNotUniform {
        /// The MDF4 file.
        path: PathBuf,
        /// The channel group (its name, or `group <n>`).
        group: String,
        /// The master channel's name.
        master: String,
        /// Zero-based sample index that ends the bad step.
        index: u64,
        /// The group's step (from its first and last time stamps, or the given rate), s.
        expected_dt_s: f64,
        /// The step found, s.
        actual_dt_s: f64,
    },

    /// Two channels of a file chosen for one recording are sampled at different rates.
    #[error(
        "{}: channel `{channel}` is sampled at {rate_hz} Hz but `{first_channel}` at {first_rate_hz} Hz; \
         one recording needs one rate: list only channels of one rate in the channel map",
        path.display()
    )]
    ChannelRatesDiffer {
        /// The recording file.
        path: PathBuf,
        /// The first channel of the recording.
        first_channel: String,
        /// Its rate, Hz.
        first_rate_hz: f64,
        /// The channel whose rate differs.
        channel: String,
        /// Its rate, Hz.
        rate_hz: f64,
    },

    /// Two channels of a file chosen for one recording hold different numbers of samples.
    #[error(
        "{}: channel `{channel}` holds {frames} samples but `{first_channel}` holds {first_frames}; \
         one recording needs channels of one length",
        path.display()
    )]
    ChannelLengthsDiffer {
        /// The recording file.
        path: PathBuf,
        /// The first channel of the recording.
        first_channel: String,
        /// Its sample count.
        first_frames: u64,
        /// The channel whose length differs.
        channel: String,
        /// Its sample count.
        frames: u64,
    },

    /// A file that states rates per channel states none for this one, and none was given.
    #[error(
        "{}: channel `{channel}` has no {property} in the file and no sample rate was given: \
         pass --rate-hz <Hz> or set `sample_rate_hz` in the channel map",
        path.display()
    )]
    ChannelRateMissing {
        /// The recording file.
        path: PathBuf,
        /// The channel.
        channel: String,
        /// The property that would give the rate, e.g. `wf_increment`.
        property: String,
    },

    /// A channel the map names is stored in a form this reader cannot turn into samples.
    #[error(
        "{}: channel `{channel}` holds {found} data; expected integers or floats",
        path.display()
    )]
    ChannelNotNumeric {
        /// The recording file.
        path: PathBuf,
        /// The channel.
        channel: String,
        /// The stored data type, e.g. `string` or `timestamp`.
        found: String,
    },
}

/// Errors of signal processing: spectra, wavelets, tacho, order tracking, TSA.
#[derive(Debug, thiserror::Error)]
pub enum DspError {
    /// An input sample is NaN or infinite.
    #[error("{what} has a non-finite sample at index {index}: {value}")]
    NonFinite {
        /// What held the sample, e.g. `signal for stats`.
        what: String,
        /// Index of the first non-finite sample.
        index: usize,
        /// The offending value (NaN, inf or -inf).
        value: f64,
    },

    /// A wavelet name that this crate does not implement.
    #[error("unsupported wavelet {name:?}: allowed {allowed}")]
    UnsupportedWavelet {
        /// The name given.
        name: String,
        /// The supported names.
        allowed: String,
    },

    /// A decomposition level deeper than the signal length allows (PyWavelets' `dwt_max_level`).
    #[error("wavelet level {level} is too deep: at most {max_level} for a signal of {len} samples")]
    LevelTooDeep {
        /// Level requested.
        level: usize,
        /// Deepest level allowed for this signal and wavelet.
        max_level: usize,
        /// Signal length in samples.
        len: usize,
    },

    /// A quantity normalised by a total whose value is zero (e.g. energy fractions of an all-zero signal).
    #[error("{what}: total is zero, fractions are undefined")]
    ZeroTotal {
        /// What was being normalised.
        what: String,
    },

    /// No spectral bin lies within the requested frequency range.
    #[error("no bin within {tol_hz} Hz of {center_hz} Hz (bins span {min_hz}..={max_hz} Hz)")]
    NoBinInRange {
        /// Requested centre frequency in Hz.
        center_hz: f64,
        /// Requested half-width in Hz.
        tol_hz: f64,
        /// Lowest bin frequency in Hz.
        min_hz: f64,
        /// Highest bin frequency in Hz.
        max_hz: f64,
    },

    /// The tacho channel never crosses its Schmitt-trigger thresholds (signal range `min`..`max`).
    #[error(
        "no tacho pulses on channel `{channel}`: thresholds low {threshold_low} / high {threshold_high} \
         are never crossed (signal range {min} .. {max}); check the tacho signal, or pass --speed-rpm \
         to estimate the speed from the mesh peak instead"
    )]
    NoTachoPulses {
        /// Channel name.
        channel: String,
        /// Lower (re-arm) threshold, in the channel's units.
        threshold_low: f64,
        /// Upper (trigger) threshold, in the channel's units.
        threshold_high: f64,
        /// Minimum sample of the channel.
        min: f64,
        /// Maximum sample of the channel.
        max: f64,
    },

    /// Fewer complete shaft revolutions than needed.
    #[error("too few shaft revolutions: needed at least {needed}, got {got}")]
    TooFewRevolutions {
        /// Minimum number of complete revolutions.
        needed: usize,
        /// Number of complete revolutions found.
        got: usize,
    },

    /// The shaft speed is too high for the sample rate (`reason` says which limit).
    #[error(
        "speed {} rpm is too high for sample rate {sample_rate_hz} Hz (max {} rpm): {reason}",
        fmt_num(*speed_rpm), fmt_num(*max_rpm)
    )]
    SpeedTooHigh {
        /// The speed that is too high, in rpm.
        speed_rpm: f64,
        /// The highest speed that would work, in rpm.
        max_rpm: f64,
        /// Sample rate, in Hz.
        sample_rate_hz: f64,
        /// Which limit is exceeded.
        reason: String,
    },

    /// The angle grid is too coarse for the slowest revolution: resampling would alias.
    #[error(
        "angular resampling would alias: {samples_per_rev} samples/rev at the slowest speed \
         {min_speed_rpm} rpm is {angular_rate_hz} samples/s, below the sample rate {sample_rate_hz} Hz; \
         use at least {needed_samples_per_rev} samples/rev"
    )]
    AngularAliasing {
        /// Samples per revolution requested.
        samples_per_rev: usize,
        /// Smallest samples per revolution that does not alias.
        needed_samples_per_rev: usize,
        /// Slowest shaft speed in the record, in rpm.
        min_speed_rpm: f64,
        /// Angular sample rate at the slowest speed, in samples/s.
        angular_rate_hz: f64,
        /// Time-domain sample rate, in Hz.
        sample_rate_hz: f64,
    },

    /// Two speeds in the search band explain the vibration's mesh family about equally well.
    #[error(
        "the speed is ambiguous: {what} fits {first_rpm:.1} rpm (score {first_score:.1} dB) and \
         {second_rpm:.1} rpm (score {second_score:.1} dB) about equally between {low_rpm:.0} and \
         {high_rpm:.0} rpm; give a closer --speed-rpm, or record a tacho"
    )]
    AmbiguousSpeed {
        /// What was searched for (e.g. "the mesh family of order 9").
        what: String,
        /// Best-scoring speed, rpm.
        first_rpm: f64,
        /// Its family score (summed prominence of the family's lines), dB.
        first_score: f64,
        /// The runner-up, rpm.
        second_rpm: f64,
        /// Its score, dB.
        second_score: f64,
        /// Lower end of the search band, rpm.
        low_rpm: f64,
        /// Upper end of the search band, rpm.
        high_rpm: f64,
    },
    /// No spectral peak inside a search band (the maximum sits on the band edge or the band is silent).
    #[error("no spectral peak for {what} inside {low_hz} .. {high_hz} Hz: {reason}")]
    NoSpectralPeak {
        /// What was searched for (e.g. "mesh order 9").
        what: String,
        /// Lower band edge, in Hz.
        low_hz: f64,
        /// Upper band edge, in Hz.
        high_hz: f64,
        /// Why the band has no usable peak.
        reason: String,
    },
}

/// Errors of a recording's features: speed source, channel and block context.
#[derive(Debug, thiserror::Error)]
pub enum FeatureError {
    /// Neither a tacho channel nor a speed estimate is available for order analysis.
    #[error(
        "{}: no speed source: {detail}; give a tacho channel in the channel map or pass --speed-rpm",
        path.display()
    )]
    NoSpeedSource {
        /// The recording (empty for recordings built in code).
        path: PathBuf,
        /// What was looked for.
        detail: String,
    },

    /// A measured or estimated pinion speed outside what a drive-axle bench runs at.
    #[error(
        "{}: pinion speed {} rpm from {what} is outside the plausible range {min_rpm} … {max_rpm} rpm \
         (check the tacho's pulses_per_rev, the teeth counts and the sample rate)",
        path.display(), fmt_num(*speed_rpm)
    )]
    SpeedOutOfRange {
        /// The recording.
        path: PathBuf,
        /// The speed found, rpm.
        speed_rpm: f64,
        /// Where it comes from, e.g. ``tacho `tacho` ``.
        what: String,
        /// Lowest speed accepted, rpm.
        min_rpm: f64,
        /// Highest speed accepted, rpm.
        max_rpm: f64,
    },

    /// An analysis step failed on one channel.
    #[error("channel `{channel}`: {source}")]
    InChannel {
        /// Channel name.
        channel: String,
        /// The underlying error.
        #[source]
        source: Box<Error>,
    },

    /// The analysis of one block of a recording failed.
    #[error("{}: block starting at {t_start_s} s: {source}", path.display())]
    InBlock {
        /// The recording.
        path: PathBuf,
        /// Start of the block, s from the start of the recording.
        t_start_s: f64,
        /// The underlying error.
        #[source]
        source: Box<Error>,
    },
}

/// Errors of signature libraries and diagnosis.
#[derive(Debug, thiserror::Error)]
pub enum DiagnoseError {
    /// One signature of the library could not be made (the model diverged, the analysis failed).
    #[error("signature at b = {backlash_mm} mm, draw {realization}: {source}")]
    Signature {
        /// Wear level of the signature, mm of total backlash.
        backlash_mm: f64,
        /// Nuisance draw index.
        realization: usize,
        /// The underlying error.
        #[source]
        source: Box<Error>,
    },

    /// The recording lacks what a diagnosis needs (a torque channel, accelerometers, a segment).
    #[error("{}: cannot diagnose: {what}: expected {expected}, got {got}", path.display())]
    NotDiagnosable {
        /// The recording.
        path: PathBuf,
        /// What is missing or wrong.
        what: String,
        /// What the diagnosis needs.
        expected: String,
        /// What the recording has.
        got: String,
    },
}

/// Errors of the monitor's history.
#[derive(Debug, thiserror::Error)]
pub enum MonitorError {
    /// The history database could not be opened, read or written.
    #[error("{}: {what}: {detail}", path.display())]
    Database {
        /// The database file, or the PostgreSQL URL without its password.
        path: PathBuf,
        /// What was being done (e.g. `storing recording run_003.wav`).
        what: String,
        /// SQLite's message.
        detail: String,
    },

    /// The history could not be written for a reason outside the recording (disk full, an I/O
    /// error, a read-only or locked file): nothing of this recording was stored, and what was
    /// committed before it stays. Not a property of the recording: a rerun stores it.
    #[error(
        "{}: {what}: {detail} (nothing of this recording was stored; the recordings committed before it stay, and a rerun once the cause is fixed stores the rest)",
        path.display()
    )]
    Storage {
        /// The database file.
        path: PathBuf,
        /// What was being done (e.g. `storing run_003.wav`).
        what: String,
        /// SQLite's message.
        detail: String,
    },

    /// The history database has a schema this build does not know.
    #[error(
        "{}: history schema version {got}: expected at most {expected} (written by a newer axlediag; upgrade it)",
        path.display()
    )]
    SchemaVersion {
        /// The database file.
        path: PathBuf,
        /// The newest schema version this build knows.
        expected: i64,
        /// The version found in the file.
        got: i64,
    },

    /// A file-name pattern for axle serials is malformed.
    #[error("invalid serial pattern `{pattern}`: expected {expected}, got {got}")]
    SerialPattern {
        /// The pattern given.
        pattern: String,
        /// What a pattern must look like.
        expected: String,
        /// What was wrong with it.
        got: String,
    },

    /// An MQTT URL (`--mqtt`) is malformed.
    #[error("invalid MQTT URL `{url}`: expected {expected}, got {got}")]
    MqttUrl {
        /// The URL given.
        url: String,
        /// What a URL must look like.
        expected: String,
        /// What was wrong with it.
        got: String,
    },

    /// The history holds nothing that matches a query (e.g. an unknown axle serial).
    #[error("{}: {what}: expected {expected}, got {got}", path.display())]
    HistoryQuery {
        /// The database file.
        path: PathBuf,
        /// What was asked for (e.g. `axle serial`).
        what: String,
        /// What the history holds.
        expected: String,
        /// What was asked.
        got: String,
    },
}

/// Result with the crate's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// Wraps an I/O error with the path it concerns.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }
}

/// Checks a parameter against a closed range; `name` is the parameter's name in the API (the
/// field or argument), which the binary maps to its flag.
///
/// # Errors
/// [`Error::InvalidArgument`] naming the parameter, the value and the range.
pub(crate) fn check_range(name: &str, value: f64, lo: f64, hi: f64, unit: &str) -> Result<f64> {
    if value.is_finite() && value >= lo && value <= hi {
        Ok(value)
    } else {
        Err(Error::InvalidArgument {
            name: name.to_string(),
            value: fmt_num(value),
            allowed: format!("{} ≤ {name} ≤ {} {unit}", fmt_num(lo), fmt_num(hi)),
        })
    }
}

/// A number for a message: 12 significant digits at most, in exponent form from 1e9 up and
/// below 1e-6 (`1e308`, not 309 digits; `-1e9`; `1e-300`), plain otherwise (`3600`, `-0.5`,
/// `195000000`).
pub fn fmt_num(x: f64) -> String {
    let r = sig12(x);
    let a = r.abs();
    if r != 0.0 && a.is_finite() && !(1e-6..1e9).contains(&a) {
        format!("{r:e}")
    } else {
        format!("{r}")
    }
}

/// `x` rounded to 12 significant digits, so that messages show `0.0004`, not `0.00039999999999999996`.
fn sig12(x: f64) -> f64 {
    format!("{x:.11e}").parse().unwrap_or(x)
}
