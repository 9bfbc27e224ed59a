//! The CSV row parser's unit tests: blocks and the stream read what the csv crate and the
//! standard float parser read, decimals at the exact path's limits, byte-order marks.

use super::*;
use crate::csv_io::{ColumnSelection, read_csv_with};
use proptest::prelude::*;

/// Both readers' results as comparable text: the recording's columns and report, or the
/// error message.
fn outcome(text: &[u8], block_bytes: usize, fast: bool) -> String {
    let columns = ColumnSelection {
        truth_rate: Some("truth_rate_dps".into()),
        ..ColumnSelection::default()
    };
    match read_csv_with(text, "test.csv", &columns, None, None, block_bytes, fast) {
        Ok((r, report)) => format!(
            "{:?} {:?} {:?} {:?} {:?}",
            r.time_s(),
            r.rates_dps(),
            r.truth_rate_dps(),
            r.gyro_names(),
            report
        ),
        Err(e) => format!("error: {e}"),
    }
}

/// One data line: mostly good rows, sometimes blank lines, CRLF, padding, a bad field, a
/// missing field, a time that goes back, or a quoted field.
fn line() -> impl Strategy<Value = (u8, i32, i32, i32)> {
    (0u8..40, -5i32..5, -3000i32..3000, -300i32..300)
}

fn render(lines: &[(u8, i32, i32, i32)]) -> Vec<u8> {
    let mut s = String::from("t_s, g0 ,g1,truth_rate_dps\n");
    let mut t = 0i64;
    for &(kind, dt, a, b) in lines {
        t += 1 + i64::from(dt.max(0));
        let row = format!(
            "{}.{:02},{},{:.3},{}",
            t / 100,
            t % 100,
            a,
            f64::from(b) / 7.0,
            b
        );
        match kind {
            0 => s.push('\n'),
            1 => s.push_str(&format!("{row}\r\n")),
            2 => s.push_str(&format!("  {row} \n")),
            3 => s.push_str(&format!("{},x,1,2\n", t)),
            4 => s.push_str(&format!("{},1,2\n", t)),
            5 => s.push_str(&format!("{},{a},{b},1\n", t - 50)),
            6 => s.push_str(&format!("{},\"{a}\",{b},1\n", t)),
            7 => s.push_str(&format!("{},inf,{b},1\n", t)),
            8 => s.push_str("\r\n"),
            _ => s.push_str(&format!("{row}\n")),
        }
    }
    s.into_bytes()
}

/// What [`crate::CsvFrames`] reads from `text`, in `outcome`'s terms: the columns and names
/// (no report), or the first error.
fn streamed(text: &[u8]) -> String {
    let columns = ColumnSelection {
        truth_rate: Some("truth_rate_dps".into()),
        ..ColumnSelection::default()
    };
    let run = || -> Result<String, CsvError> {
        let mut frames = crate::CsvFrames::new(text, "test.csv", &columns, None)?;
        let names = frames.gyro_names();
        let (mut time_s, mut rates, mut truth) = (Vec::new(), Vec::new(), Vec::new());
        while let Some(f) = frames.next_frame()? {
            time_s.push(f.time_s);
            rates.extend_from_slice(f.rates_dps);
            truth.extend(f.truth_rate_dps);
        }
        Ok(format!(
            "{time_s:?} {rates:?} {:?} {names:?}",
            Some(&truth[..])
        ))
    };
    run().unwrap_or_else(|e| format!("error: {e}"))
}

/// `outcome` without the report (which the stream does not make).
fn without_report(outcome: &str) -> String {
    match outcome.find(" ReadReport") {
        Some(i) => outcome[..i].to_string(),
        None => outcome.to_string(),
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]
    /// The stream reads line by line what the whole-file reader reads (the same data, the
    /// same first error and message), quoted fields and lone `\r` included.
    #[test]
    fn the_stream_reads_what_the_whole_file_reader_reads(
        lines in proptest::collection::vec(line(), 0..60),
    ) {
        let text = render(&lines);
        prop_assert_eq!(streamed(&text), without_report(&outcome(&text, BLOCK_BYTES, true)));
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]
    /// The block parser gives exactly what the csv crate gives (data, lines in the report,
    /// the first error and its message), for any block size.
    #[test]
    fn blocks_read_what_the_csv_crate_reads(
        lines in proptest::collection::vec(line(), 0..60),
        block_bytes in 1usize..200,
    ) {
        let text = render(&lines);
        let reference = outcome(&text, block_bytes, false);
        prop_assert_eq!(outcome(&text, block_bytes, true), reference.clone());
        prop_assert_eq!(outcome(&text, BLOCK_BYTES, true), reference);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(4000))]
    /// Where fast-float2 reads a number from the start of a text (whole, or a prefix
    /// as the line scan does), the standard library reads the same value from those bytes.
    #[test]
    fn fast_float_agrees_with_the_standard_parser(
        text in "[-+]?[0-9]{0,25}[.]?[0-9]{0,25}([eE][-+]?[0-9]{0,4})?[, x]?|[-+0-9.eEinfatyINFATY_ x,]{0,12}",
    ) {
        if let Ok((v, used)) = fast_float2::parse_partial::<f64, _>(text.as_bytes()) {
            let reference = text[..used].parse::<f64>();
            prop_assert!(reference.is_ok(), "fast-float2 read {:?} as {v}, std refuses it", &text[..used]);
            let r = reference.unwrap();
            prop_assert!(r.to_bits() == v.to_bits() || (r.is_nan() && v.is_nan()), "{text:?}: {v} vs {r}");
        }
        if let Ok(v) = fast_float2::parse::<f64, _>(text.as_bytes()) {
            let reference = text.parse::<f64>();
            prop_assert!(reference.is_ok(), "fast-float2 read {text:?} as {v}, std refuses it");
            let r = reference.unwrap();
            prop_assert!(r.to_bits() == v.to_bits() || (r.is_nan() && v.is_nan()), "{text:?}: {v} vs {r}");
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(4000))]
    /// Where the plain-decimal path reads a number from the start of a text, it takes the
    /// bytes fast-float2 takes and gives the standard library's value of them, bit for bit.
    #[test]
    fn plain_decimals_read_what_fast_float_and_the_standard_parser_read(
        text in "-?[0-9]{0,22}[.]?[0-9]{0,22}([eE][-+]?[0-9]{0,3})?[,. x\r\n]?|[-+0-9.eE, x]{0,12}",
    ) {
        if let Some((v, used)) = plain_decimal(text.as_bytes()) {
            let (f, f_used) = fast_float2::parse_partial::<f64, _>(text.as_bytes())
                .map_err(|e| TestCaseError::fail(format!("{text:?}: fast-float2 refuses: {e:?}")))?;
            prop_assert_eq!(used, f_used, "{:?}", text);
            prop_assert_eq!(v.to_bits(), f.to_bits(), "{:?}", text);
            let r: f64 = text[..used].parse().map_err(|e| TestCaseError::fail(format!("{text:?}: {e}")))?;
            prop_assert_eq!(v.to_bits(), r.to_bits(), "{:?}", text);
            prop_assert_eq!(parse_f64(&text.as_bytes()[..used]).map(f64::to_bits), Some(r.to_bits()));
        }
    }
}

#[test]
fn plain_decimals_at_the_limits_of_the_exact_path() {
    // 2^53 itself and one more, 19 digits and 20, 16 digits below 2^53 and 19 above, signed zero, a point alone or at the end.
    for (text, expected) in [
        ("9007199254740992", Some(16)),
        ("9007199254740993", None),
        ("0.000000000000000001", Some(20)),
        ("0.0000000000000000001", None),
        ("123456789.0123456", Some(17)),
        ("1234567890.123456789", None),
        ("-0.000", Some(6)),
        ("1.", Some(2)),
        (".5", Some(2)),
        ("-.5,", Some(3)),
        (".", None),
        ("-", None),
        ("1e5", None),
        ("1.5E-3", None),
        ("+1", None),
    ] {
        let got = plain_decimal(text.as_bytes());
        assert_eq!(got.map(|(_, used)| used), expected, "{text:?}");
        if let Some((v, used)) = got {
            let r: f64 = text[..used].parse().unwrap();
            assert_eq!(v.to_bits(), r.to_bits(), "{text:?}");
        }
    }
    assert!(plain_decimal(b"-0.000").unwrap().0.is_sign_negative());
}

#[test]
fn a_byte_order_mark_blank_lines_and_a_last_line_without_newline_read_alike() {
    for text in [
        &b"\xef\xbb\xbft_s,g\n0,1\n1,2"[..],
        b"\n\n\r\nt_s,g\r\n0,1\r\n\r\n1,2\r",
        b"t_s,g\n0,1\r2,3\n",
        b"t_s,g\n",
        b"",
        b"\n\n",
    ] {
        assert_eq!(outcome(text, 3, true), outcome(text, 3, false), "{text:?}");
        let columns = ColumnSelection::default();
        let whole = read_csv_with(text, "test.csv", &columns, None, None, 3, true)
            .map(|(r, _)| format!("{:?} {:?}", r.time_s(), r.rates_dps()));
        let stream = (|| -> Result<String, CsvError> {
            let mut frames = crate::CsvFrames::new(text, "test.csv", &columns, None)?;
            let (mut t, mut g) = (Vec::new(), Vec::new());
            while let Some(f) = frames.next_frame()? {
                t.push(f.time_s);
                g.extend_from_slice(f.rates_dps);
            }
            Ok(format!("{t:?} {g:?}"))
        })();
        assert_eq!(
            stream.map_err(|e| e.to_string()),
            whole.map_err(|e| e.to_string()),
            "{text:?}"
        );
    }
}
