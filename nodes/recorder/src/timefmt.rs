//! Wall-clock instants as `ros2 bag info` prints them, without a date-time dependency.

const MONTHS: [&str; 12] = [
    "Jan", "Feb", "Mar", "Apr", "May", "Jun", "Jul", "Aug", "Sep", "Oct", "Nov", "Dec",
];

/// `(year, month 1..=12, day 1..=31)` of a day count since 1970-01-01 (proleptic Gregorian;
/// H. Hinnant's `civil_from_days`).
fn civil_from_days(days: i64) -> (i64, u32, u32) {
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let month = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    let year = yoe + era * 400 + i64::from(month <= 2);
    (year, month, day)
}

/// `Dec 13 2026 03:19:37.123456789 (1765595977.123456789)`, UTC.
pub fn format_instant_ns(ns_since_epoch: u64) -> String {
    let secs = ns_since_epoch / 1_000_000_000;
    let frac_ns = ns_since_epoch % 1_000_000_000;
    let days = (secs / 86_400) as i64;
    let tod = secs % 86_400;
    let (y, m, d) = civil_from_days(days);
    let month = MONTHS[(m as usize).saturating_sub(1).min(11)];
    format!(
        "{month} {d:02} {y} {:02}:{:02}:{:02}.{frac_ns:09} ({secs}.{frac_ns:09})",
        tod / 3600,
        tod % 3600 / 60,
        tod % 60
    )
}

/// `4.001004627s`.
pub fn format_duration_ns(ns: u64) -> String {
    format!("{}.{:09}s", ns / 1_000_000_000, ns % 1_000_000_000)
}

/// `16.1 KiB`.
pub fn format_size(bytes: u64) -> String {
    const UNITS: [&str; 5] = ["B", "KiB", "MiB", "GiB", "TiB"];
    let mut value = bytes as f64;
    let mut unit = 0;
    while value >= 1024.0 && unit + 1 < UNITS.len() {
        value /= 1024.0;
        unit += 1;
    }
    if unit == 0 {
        format!("{bytes} B")
    } else {
        format!("{value:.1} {}", UNITS[unit])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_instants() {
        assert_eq!(
            format_instant_ns(0),
            "Jan 01 1970 00:00:00.000000000 (0.000000000)"
        );
        // 2024-05-13 17:00:32 UTC, leap-year date after February.
        assert_eq!(
            format_instant_ns(1_715_619_632_446_937_055),
            "May 13 2024 17:00:32.446937055 (1715619632.446937055)"
        );
        assert_eq!(civil_from_days(19_782), (2024, 2, 29));
    }

    #[test]
    fn sizes_and_durations() {
        assert_eq!(format_size(512), "512 B");
        assert_eq!(format_size(16_487), "16.1 KiB");
        assert_eq!(format_duration_ns(4_001_004_627), "4.001004627s");
    }
}
