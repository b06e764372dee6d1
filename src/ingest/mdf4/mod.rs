//! ASAM MDF 4.x files (`.mf4`, and `.mdf` when it is version 4), read to the block layout of
//! the ASAM MDF 4 standard, and a small writer.
//!
//! Opening a file walks its metadata (identification, `##HD`, every `##DG`, `##CG`, `##CN`,
//! `##CC`, `##TX`/`##MD` and the data block lists), then reads each channel group's first and
//! last time stamps; samples are then read block by block, so a long recording is never held in
//! memory. Every offset and length is checked against the file and capped; a fault is a typed
//! error ([`IngestError::Mdf4Format`], [`IngestError::Mdf4Truncated`],
//! [`IngestError::Mdf4Unsupported`]), never a panic.
//!
//! | part | read |
//! |---|---|
//! | identification | `MDF     `, versions 4.00 … 4.x; MDF 3 and unfinalized files (`UnFinMF `) are unsupported |
//! | header | `hd_start_time_ns` (UTC) → start time, plus the first time stamp of the group read; the comment's `common_properties` `<e name="serial">` (or `axle_serial`, `serial_number`, a `serial` in a `<tree name="DUT">` or `UUT`, …) → axle serial, unless the map gives one |
//! | channel groups | every `##CG` of every `##DG`; names from `cg_tx_acq_name` (else `group <n>`, counted over the file as asammdf does) |
//! | channels | name (`cn_tx_name`), unit (`cn_md_unit`, else the conversion's `cc_md_unit`); masters are the groups' time bases, not channels |
//! | data types | unsigned and signed integers of 1 … 64 bits at any bit offset, IEEE floats of 16, 32, 64 bits; little- and big-endian; virtual channels (the record index) |
//! | conversions | identity, linear, rational, table with and without interpolation, range table; value-to-text makes a channel non-numeric, algebraic is unsupported |
//! | time base | the group's master (`cn_type` 2, or a virtual master 3 through its conversion), sync type time: rate = (records − 1) / (last − first time stamp); every step is checked while reading ([`IngestError::Mdf4TimeNotUniform`]) |
//! | data | `##DT`, `##DL` chains, `##HL`, `##DZ` (deflate and transposed deflate); sorted groups and unsorted data groups (record IDs of 1, 2, 4, 8 bytes, variable-length signal data records skipped) |
//!
//! Not read: invalidation bits (samples are read as stored), column-oriented storage and list
//! data (`##DV`, `##DI`, `##LD`, MDF 4.2), zstd and LZ4 compression, remote masters, channel
//! arrays and structures (non-numeric), signal data of variable length (non-numeric).

mod blocks;
mod conversion;
mod decode;
mod layout;
mod source;
mod stream;
mod write;

pub(crate) use source::Mdf4Source;
pub use write::{
    Mdf4Abscissa, Mdf4Column, Mdf4Group, Mdf4Header, Mdf4Master, Mdf4Storage, write_mdf4_groups,
    write_mdf4_to,
};

#[cfg(doc)]
use crate::error::IngestError;
