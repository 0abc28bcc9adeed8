//! CF time: instants as seconds since 1970-01-01T00:00:00Z (the proleptic Gregorian calendar,
//! which is CF's `standard`/`gregorian` calendar for every instant after 1582-10-15), units
//! `"<unit> since <instant>"`, and ISO 8601 instants such as `2015-11-16T06:00:00Z`.

/// Days from 1970-01-01 to the date `y-m-d` of the proleptic Gregorian calendar (Howard
/// Hinnant's `days_from_civil`: shift the year to start in March, so the leap day is last).
pub fn days_from_civil(y: i64, m: i64, d: i64) -> i64 {
    let y = if m <= 2 { y - 1 } else { y };
    let era = y.div_euclid(400);
    let yoe = y - era * 400;
    let mp = (m + 9) % 12;
    let doy = (153 * mp + 2) / 5 + d - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

/// The date `(y, m, d)` of day `z` after 1970-01-01 (Howard Hinnant's `civil_from_days`, the
/// inverse of [`days_from_civil`]).
pub fn civil_from_days(z: i64) -> (i64, i64, i64) {
    let z = z + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    (yoe + era * 400 + (m <= 2) as i64, m, d)
}

/// The instant `seconds` after 1970-01-01T00:00:00Z as ISO 8601, `YYYY-MM-DDThh:mm:ssZ`
/// (rounded to the second): what [`parse_instant`] reads back.
pub fn format_instant(seconds: f64) -> String {
    let s = seconds.round() as i64;
    let (days, rem) = (s.div_euclid(86_400), s.rem_euclid(86_400));
    let (y, m, d) = civil_from_days(days);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

/// Whether `y` is a Gregorian leap year.
fn leap(y: i64) -> bool {
    (y % 4 == 0 && y % 100 != 0) || y % 400 == 0
}

/// Seconds since 1970-01-01T00:00:00Z of an instant written `YYYY-MM-DD`, optionally followed
/// (after `T` or spaces) by `hh:mm`, `hh:mm:ss` or `hh:mm:ss.fff`, optionally followed by `Z`,
/// `UTC` or an offset `+hh:mm` / `-hh:mm` / `+hh`. The fields may have fewer digits
/// (`2016-1-9 0:0:0`, as some CF files write them).
pub fn parse_instant(text: &str) -> Result<f64, String> {
    let bad = |why: &str| {
        format!(
            "`{text}` is not an instant ({why}); write it as YYYY-MM-DDThh:mm:ssZ, e.g. 2015-11-16T06:00:00Z"
        )
    };
    let s = text.trim();
    let (date, rest) = match s.find(['T', ' ']) {
        Some(i) => (&s[..i], s[i + 1..].trim()),
        None => (s, ""),
    };
    let parts: Vec<&str> = date.split('-').collect();
    // A negative year would start with '-'; CF forecasts have none.
    if parts.len() != 3 {
        return Err(bad("the date must be YYYY-MM-DD"));
    }
    let num = |p: &str, what: &str| -> Result<i64, String> {
        if p.is_empty() || p.len() > 4 || !p.bytes().all(|b| b.is_ascii_digit()) {
            return Err(bad(&format!("bad {what} `{p}`")));
        }
        p.parse::<i64>()
            .map_err(|_| bad(&format!("bad {what} `{p}`")))
    };
    let (y, m, d) = (
        num(parts[0], "year")?,
        num(parts[1], "month")?,
        num(parts[2], "day")?,
    );
    if !(1..=12).contains(&m) {
        return Err(bad("the month must be 1 to 12"));
    }
    let month_days = [
        31,
        if leap(y) { 29 } else { 28 },
        31,
        30,
        31,
        30,
        31,
        31,
        30,
        31,
        30,
        31,
    ];
    if d < 1 || d > month_days[(m - 1) as usize] {
        return Err(bad("no such day in that month"));
    }
    let mut seconds = days_from_civil(y, m, d) as f64 * 86_400.0;
    // The time of day and the zone.
    let mut rest = rest;
    let mut offset = 0.0;
    for (suffix, _) in [("UTC", ()), ("Z", ())] {
        if let Some(r) = rest.strip_suffix(suffix) {
            rest = r.trim_end();
        }
    }
    if let Some(i) = rest.rfind(['+', '-']).filter(|&i| i > 0) {
        let zone = &rest[i..];
        let sign = if zone.starts_with('-') { -1.0 } else { 1.0 };
        let z: Vec<&str> = zone[1..].split(':').collect();
        let h = num(z[0], "zone hour")? as f64;
        let mi = if z.len() > 1 {
            num(z[1], "zone minute")? as f64
        } else {
            0.0
        };
        offset = sign * (h * 3600.0 + mi * 60.0);
        rest = rest[..i].trim_end();
    }
    if !rest.is_empty() {
        let hms: Vec<&str> = rest.split(':').collect();
        if hms.len() < 2 || hms.len() > 3 {
            return Err(bad("the time must be hh:mm or hh:mm:ss"));
        }
        let h = num(hms[0], "hour")?;
        let mi = num(hms[1], "minute")?;
        let sec: f64 = match hms.get(2) {
            Some(p) => p
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite() && (0.0..61.0).contains(v))
                .ok_or_else(|| bad(&format!("bad second `{p}`")))?,
            None => 0.0,
        };
        if h > 24 || mi > 59 {
            return Err(bad("the hour must be 0 to 24 and the minute 0 to 59"));
        }
        seconds += h as f64 * 3600.0 + mi as f64 * 60.0 + sec;
    }
    Ok(seconds - offset)
}

/// A CF time unit `"<unit> since <instant>"`: `(seconds per unit, epoch seconds of the
/// reference instant)`. Units: seconds (`s`, `sec`, `second(s)`), minutes (`min`,
/// `minute(s)`), hours (`h`, `hr`, `hour(s)`), days (`d`, `day(s)`).
pub fn parse_units(units: &str) -> Result<(f64, f64), String> {
    let lower = units.trim().to_ascii_lowercase();
    let Some((unit, since)) = lower.split_once(" since ") else {
        return Err(format!(
            "`{units}` is not a CF time unit: expected `<seconds|minutes|hours|days> since <instant>`"
        ));
    };
    let scale = match unit.trim() {
        "s" | "sec" | "secs" | "second" | "seconds" => 1.0,
        "min" | "mins" | "minute" | "minutes" => 60.0,
        "h" | "hr" | "hrs" | "hour" | "hours" => 3600.0,
        "d" | "day" | "days" => 86_400.0,
        other => {
            return Err(format!(
                "`{units}`: unknown time unit `{other}` (use seconds, minutes, hours or days; months and years have no fixed length)"
            ));
        }
    };
    // The instant in its original case is not needed: digits, separators and Z/UTC only.
    let since = since
        .trim()
        .replace("utc", "UTC")
        .replace('t', "T")
        .replace('z', "Z");
    Ok((scale, parse_instant(&since)?))
}

/// Whether a CF `calendar` attribute names the proleptic Gregorian calendar this module uses.
pub fn calendar_is_gregorian(calendar: &str) -> bool {
    matches!(
        calendar.trim().to_ascii_lowercase().as_str(),
        "standard" | "gregorian" | "proleptic_gregorian"
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Reference values worked out by hand: 1970-01-01 is day 0; 2000-03-01 is 30 years of
    /// 365 days plus 7 leap days (1972, ..., 1996), plus Jan (31) and Feb 2000 (29, a leap
    /// year as 2000 is divisible by 400): 10950 + 7 + 60 = 11017; 1950-01-01 is 20 years of
    /// 365 days and 5 leap days (1952, ..., 1968) before the epoch: -7305.
    #[test]
    fn civil_days_against_hand_counts() {
        assert_eq!(days_from_civil(1970, 1, 1), 0);
        assert_eq!(days_from_civil(1970, 1, 2), 1);
        assert_eq!(days_from_civil(2000, 3, 1), 11_017);
        assert_eq!(days_from_civil(1950, 1, 1), -7_305);
        assert_eq!(days_from_civil(1969, 12, 31), -1);
    }

    /// 2015-11-16T06:00:00Z = 16755 days (1970..2015: 45 years, 11 leap days: 16436; Jan–Oct
    /// 2015: 304 days; then 15 days) and 6 hours: 1447653600 s (also `date -u -d` on this
    /// machine).
    /// The inverse, on the same hand counts and on every day from 1900 to 2100; an instant
    /// written and read back is the same second.
    #[test]
    fn civil_dates_and_instants_round_trip() {
        assert_eq!(civil_from_days(11_017), (2000, 3, 1));
        assert_eq!(civil_from_days(-7_305), (1950, 1, 1));
        assert_eq!(civil_from_days(-1), (1969, 12, 31));
        for z in days_from_civil(1900, 1, 1)..days_from_civil(2100, 1, 1) {
            let (y, m, d) = civil_from_days(z);
            assert_eq!(days_from_civil(y, m, d), z);
        }
        assert_eq!(format_instant(1_447_653_600.0), "2015-11-16T06:00:00Z");
        assert_eq!(
            format_instant(1_447_653_600.0 + 86_399.6),
            "2015-11-17T06:00:00Z"
        );
        let t = 1_447_653_600.0 + 12_345.0;
        assert_eq!(parse_instant(&format_instant(t)).unwrap(), t);
    }

    #[test]
    fn instants_in_every_accepted_spelling() {
        let want = 1_447_653_600.0;
        for s in [
            "2015-11-16T06:00:00Z",
            "2015-11-16 06:00:00",
            "2015-11-16T06:00",
            "2015-11-16 6:0:0 UTC",
            "2015-11-16T08:00:00+02:00",
            "2015-11-16T05:00:00-01",
            "2015-11-16T06:00:00.000Z",
        ] {
            assert_eq!(parse_instant(s).unwrap(), want, "{s}");
        }
        assert_eq!(parse_instant("2015-11-16").unwrap(), want - 6.0 * 3600.0);
        for bad in [
            "2015-13-01",
            "2015-02-29",
            "yesterday",
            "2015-11-16T25:00",
            "2015/11/16",
        ] {
            let e = parse_instant(bad).unwrap_err();
            assert!(e.contains(bad) && e.contains("YYYY-MM-DD"), "{e}");
        }
        assert!(parse_instant("2016-02-29").is_ok());
    }

    #[test]
    fn units_of_the_shared_files() {
        assert_eq!(
            parse_units("seconds since 1970-01-01 00:00:00").unwrap(),
            (1.0, 0.0)
        );
        assert_eq!(
            parse_units("hours since 1950-01-01").unwrap(),
            (3600.0, -7_305.0 * 86_400.0)
        );
        let (s, e) = parse_units("days since 2000-01-01T00:00:00Z").unwrap();
        assert_eq!((s, e), (86_400.0, 10_957.0 * 86_400.0));
        assert!(
            parse_units("months since 2000-01-01")
                .unwrap_err()
                .contains("months")
        );
        assert!(parse_units("hours").unwrap_err().contains("since"));
        assert!(calendar_is_gregorian("Gregorian") && !calendar_is_gregorian("360_day"));
    }
}
