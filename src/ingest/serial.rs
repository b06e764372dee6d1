//! The axle serial that bench software writes into a file's own metadata (TDMS root properties,
//! the MDF4 header comment): which property names hold it, and how it meets the channel map's.

/// Property names that hold the serial of the unit under test, lowercase without separators.
const SERIAL_KEYS: [&str; 9] = [
    "serial",
    "serialnumber",
    "serialno",
    "axleserial",
    "axleserialnumber",
    "uutserial",
    "uutserialnumber",
    "dutserial",
    "dutserialnumber",
];

/// True when a property called `name` holds the unit's serial: `serial`, `Serial Number`,
/// `SerialNumber`, `UUT_serial`, `DUT serial`, `axle-serial`, … (any case; spaces, `_`, `-`, `.`
/// and other separators ignored).
pub(crate) fn is_serial_key(name: &str) -> bool {
    let key: String = name
        .chars()
        .filter(|c| c.is_alphanumeric())
        .flat_map(char::to_lowercase)
        .collect();
    SERIAL_KEYS.contains(&key.as_str())
}

/// A serial the file states: the property it came from and its value.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct FileSerial {
    /// The property's name as the file writes it (for messages).
    pub property: String,
    /// The serial, trimmed.
    pub value: String,
}

impl FileSerial {
    /// The serial of property `property` = `value`, when the name says serial and the value is
    /// not blank.
    pub(crate) fn of(property: &str, value: &str) -> Option<FileSerial> {
        let value = value.trim();
        (is_serial_key(property) && !value.is_empty()).then(|| FileSerial {
            property: property.to_string(),
            value: value.to_string(),
        })
    }
}

/// The recording's axle serial: the map's, else the file's. The map is what the engineer wrote
/// for this recording, so when both give one and they differ the map's wins and `warnings` gets
/// a sentence naming both.
pub(crate) fn merge(
    map: Option<String>,
    file: Option<&FileSerial>,
    warnings: &mut Vec<String>,
) -> Option<String> {
    let map = map.filter(|s| !s.trim().is_empty());
    match (map, file) {
        (Some(m), Some(f)) => {
            if m.trim() != f.value {
                warnings.push(format!(
                    "axle serial `{}` of the channel map differs from `{}` in the file (property `{}`); the map's is used",
                    m.escape_debug(),
                    f.value.escape_debug(),
                    f.property.escape_debug()
                ));
            }
            Some(m)
        }
        (m, f) => m.or_else(|| f.map(|f| f.value.clone())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn serial_keys_match_in_any_case_and_with_any_separator() {
        for k in [
            "serial",
            "Serial Number",
            "SerialNumber",
            "serial_number",
            "UUT_serial",
            "DUT serial",
            "axle-serial",
            "AXLE_SERIAL",
            "Serial.No",
        ] {
            assert!(is_serial_key(k), "{k}");
        }
        for k in ["axle", "DAQ serial", "serials", "name", ""] {
            assert!(!is_serial_key(k), "{k}");
        }
        assert_eq!(FileSerial::of("serial", "  "), None);
    }

    #[test]
    fn the_map_wins_over_the_file_and_a_difference_is_a_warning() {
        let f = FileSerial::of("UUT Serial", " AX-7 ");
        let mut w = Vec::new();
        assert_eq!(merge(None, f.as_ref(), &mut w).as_deref(), Some("AX-7"));
        assert_eq!(
            merge(Some("AX-7".into()), f.as_ref(), &mut w).as_deref(),
            Some("AX-7")
        );
        assert!(w.is_empty());
        assert_eq!(
            merge(Some("AX-8".into()), f.as_ref(), &mut w).as_deref(),
            Some("AX-8")
        );
        assert_eq!(w.len(), 1);
        assert!(
            w[0].contains("`AX-8`") && w[0].contains("`AX-7`") && w[0].contains("UUT Serial"),
            "{}",
            w[0]
        );
        assert_eq!(merge(Some(" ".into()), None, &mut w), None);
    }
}
