//! `convert --start-time`: where a converted log sits on the clock.
//!
//! The dataset formats (ETH/UCY, NGSIM, Argoverse) are converted with time counted from their
//! first row, so their logs would start in January 1970, which viewers such as Foxglove show
//! as such. By default they are placed at [`DEFAULT_START`] (2020-01-01T00:00:00Z) plus those
//! times; a whole number of seconds, so every model's tick grid (multiples of its `dt`) stays
//! aligned. MCAP inputs keep their log times. `--start-time` moves any log so that its first
//! message is at the time given.

use crate::error::{CliError, CliResult};

/// The default start of ETH/UCY and Argoverse logs, as written in the docs.
pub const DEFAULT_START: &str = "2020-01-01T00:00:00Z";
/// [`DEFAULT_START`] in nanoseconds since the Unix epoch.
pub const DEFAULT_START_NS: u64 = 1_577_836_800_000_000_000;

/// Where to put a converted log.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StartTime {
    /// Relative formats at [`DEFAULT_START_NS`] + their frame times; absolute ones unchanged.
    Default,
    /// The first message at this time (ns since the Unix epoch).
    At(u64),
}

/// `2020-01-01T00:00:00Z`, `2020-01-01T00:00:00.5Z`, `2020-01-01` or seconds since the Unix
/// epoch (`1577836800`) → ns since the Unix epoch.
pub fn parse(s: &str) -> CliResult<u64> {
    let bad = || {
        CliError(format!(
            "--start-time {s}: expected UTC as YYYY-MM-DDTHH:MM:SS[.fff]Z (or YYYY-MM-DD), or \
             seconds since 1970-01-01, between 1970 and 2554"
        ))
    };
    let s = s.trim();
    if let Ok(secs) = s.parse::<f64>() {
        if !(secs.is_finite() && (0.0..1.8e10).contains(&secs)) {
            return Err(bad());
        }
        return Ok((secs * 1e9).round() as u64);
    }
    let (date, time) = match s.split_once(['T', 't', ' ']) {
        Some((d, t)) => (d, Some(t)),
        None => (s, None),
    };
    let num = |t: &str| t.parse::<u64>().map_err(|_| bad());
    let d: Vec<&str> = date.split('-').collect();
    let [y, m, day] = d.as_slice() else {
        return Err(bad());
    };
    let (y, m, day) = (num(y)?, num(m)?, num(day)?);
    if !(1970..=2553).contains(&y) || !(1..=12).contains(&m) || day < 1 || day > days_in(y, m) {
        return Err(bad());
    }
    let mut ns = days_from_civil(y, m, day) * 86_400 * 1_000_000_000;
    if let Some(t) = time {
        let t = t
            .strip_suffix('Z')
            .or_else(|| t.strip_suffix('z'))
            .or_else(|| t.strip_suffix("+00:00"))
            .ok_or_else(bad)?;
        let (hms, frac) = t.split_once('.').unwrap_or((t, ""));
        let p: Vec<&str> = hms.split(':').collect();
        let [h, mi, sec] = p.as_slice() else {
            return Err(bad());
        };
        let (h, mi, sec) = (num(h)?, num(mi)?, num(sec)?);
        if h > 23
            || mi > 59
            || sec > 59
            || frac.len() > 9
            || !frac.bytes().all(|b| b.is_ascii_digit())
        {
            return Err(bad());
        }
        let frac_ns = if frac.is_empty() {
            0
        } else {
            num(frac)? * 10u64.pow(9 - frac.len() as u32)
        };
        ns += ((h * 60 + mi) * 60 + sec) * 1_000_000_000 + frac_ns;
    }
    Ok(ns)
}

fn days_in(y: u64, m: u64) -> u64 {
    match m {
        2 if (y.is_multiple_of(4) && !y.is_multiple_of(100)) || y.is_multiple_of(400) => 29,
        2 => 28,
        4 | 6 | 9 | 11 => 30,
        _ => 31,
    }
}

/// Days since 1970-01-01 of a proleptic Gregorian date (y >= 1970).
fn days_from_civil(y: u64, m: u64, d: u64) -> u64 {
    let (y, m) = if m <= 2 { (y - 1, m + 9) } else { (y, m - 3) };
    let era = y / 400;
    let yoe = y - era * 400;
    let doy = (153 * m + 2) / 5 + d - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

/// The shift (ns) to add to every time of a log whose first message is at `first_ns`;
/// `relative` for formats that count from their first frame.
pub fn shift(start: StartTime, relative: bool, first_ns: u64, last_ns: u64) -> CliResult<i128> {
    let shift = match start {
        StartTime::Default if relative => i128::from(DEFAULT_START_NS),
        StartTime::Default => 0,
        StartTime::At(t) => i128::from(t) - i128::from(first_ns),
    };
    if i128::from(last_ns) + shift > i128::from(u64::MAX) {
        return Err(CliError(
            "--start-time: the log would end after the year 2554".to_string(),
        ));
    }
    Ok(shift)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_epoch_is_what_the_docs_say() {
        assert_eq!(parse(DEFAULT_START).unwrap(), DEFAULT_START_NS);
        // On every tick grid of the shipped models (0.1, 0.2, 0.4 s).
        assert_eq!(DEFAULT_START_NS % 400_000_000, 0);
        assert_eq!(DEFAULT_START_NS % 200_000_000, 0);
    }

    #[test]
    fn dates_parse_as_utc() {
        // Independent values: `date -u -d 2026-12-16T05:04:24Z +%s` = 1797397464.
        assert_eq!(
            parse("2026-12-16T05:04:24Z").unwrap(),
            1_797_397_464_000_000_000
        );
        assert_eq!(parse("1970-01-01").unwrap(), 0);
        assert_eq!(parse("2000-02-29").unwrap(), 951_782_400_000_000_000);
        assert_eq!(
            parse("2020-01-01T00:00:00.25Z").unwrap(),
            DEFAULT_START_NS + 250_000_000
        );
        assert_eq!(parse("1577836800").unwrap(), DEFAULT_START_NS);
        for bad in [
            "2021-02-29",
            "2020-13-01",
            "2020-01-01T24:00:00Z",
            "2020-01-01T10:00:00",
            "yesterday",
            "-5",
            "1969-12-31",
        ] {
            assert!(parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn shifts_place_the_first_message() {
        assert_eq!(
            shift(StartTime::Default, true, 0, 10).unwrap(),
            DEFAULT_START_NS as i128
        );
        assert_eq!(shift(StartTime::Default, false, 7, 10).unwrap(), 0);
        assert_eq!(shift(StartTime::At(100), false, 7, 10).unwrap(), 93);
        assert!(shift(StartTime::At(u64::MAX - 1), false, 0, 10).is_err());
    }
}
