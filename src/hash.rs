//! The crate's stable content hash: 64-bit FNV-1a, the key of every file hash and cache key
//! (model, housing, wear and signature files; library keys).

/// 64-bit FNV-1a hash: a stable content key for caches (not cryptographic).
pub(crate) fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}
