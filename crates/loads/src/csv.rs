//! Streaming reader of load-factor samples from CSV (for tests, profiles from other tools, and
//! users without a bag).
//!
//! The first line that is neither empty nor a `#` comment is the header. Columns (names
//! case-insensitive, any order; other columns are ignored):
//!
//! | column | meaning |
//! |---|---|
//! | `t_s` (or `t`, `time_s`) | time \[s\], required |
//! | exactly one of `n_z` \[g\], `a_z_flu_mps2` \[m/s^2, body FLU\], `a_z_frd_mps2` \[m/s^2, body FRD, HIGHRES_IMU\], `zacc_mg` \[milli-g, body FRD, SCALED_IMU/RAW_IMU\] | the load |
//! | `airspeed_mps` (or `airspeed`) | equivalent airspeed \[m/s\], optional; empty = unknown |
//! | `wing_released`, `wing_all_locked` | wing state (0/1/true/false), optional, both or neither; empty = unchanged |
//!
//! Values may be quoted. A bad line gives an [`Error::Csv`] naming file, line, byte offset and
//! column; the reader then goes on with the next line, so a caller may skip it.

use std::fs::File;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};

use crate::accel::{n_z_from_flu, n_z_from_frd, n_z_from_milli_g_frd};
use crate::error::{Error, Result};
use crate::monitor::{LoadSample, WingState};

/// How the load column is expressed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoadColumn {
    /// Load factor \[g\].
    NZ,
    /// Specific force z in body FLU \[m/s^2\].
    AzFlu,
    /// Specific force z in body FRD \[m/s^2\].
    AzFrd,
    /// Specific force z in body FRD \[milli-g\].
    ZaccMilliG,
}

impl LoadColumn {
    fn name(self) -> &'static str {
        match self {
            LoadColumn::NZ => "n_z",
            LoadColumn::AzFlu => "a_z_flu_mps2",
            LoadColumn::AzFrd => "a_z_frd_mps2",
            LoadColumn::ZaccMilliG => "zacc_mg",
        }
    }

    fn to_n_z(self, v: f64) -> f64 {
        match self {
            LoadColumn::NZ => v,
            LoadColumn::AzFlu => n_z_from_flu(v),
            LoadColumn::AzFrd => n_z_from_frd(v),
            LoadColumn::ZaccMilliG => n_z_from_milli_g_frd(v),
        }
    }
}

/// One CSV row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CsvRecord {
    /// The sample.
    pub sample: LoadSample,
    /// The wing state given on this row, if any.
    pub wing: Option<WingState>,
    /// 1-based line number.
    pub line: u64,
}

#[derive(Debug, Clone)]
struct Columns {
    t: usize,
    load: (usize, LoadColumn),
    airspeed: Option<usize>,
    wing: Option<(usize, usize)>,
    names: Vec<String>,
}

/// An iterator over the rows of a sample CSV.
#[derive(Debug)]
pub struct CsvSamples<R> {
    reader: R,
    path: PathBuf,
    line: u64,
    offset: u64,
    cols: Columns,
    buf: String,
    raw: Vec<u8>,
}

/// Opens a sample CSV file and reads its header.
///
/// # Errors
/// [`Error::Io`] if it cannot be opened; [`Error::Csv`] for a missing or bad header.
pub fn open(path: impl AsRef<Path>) -> Result<CsvSamples<BufReader<File>>> {
    let path = path.as_ref();
    let f = File::open(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })?;
    from_reader(BufReader::new(f), path)
}

fn unquote(s: &str) -> &str {
    let s = s.trim();
    s.strip_prefix('"')
        .and_then(|x| x.strip_suffix('"'))
        .unwrap_or(s)
        .trim()
}

/// Reads the header from `reader` (named `path` in errors).
///
/// # Errors
/// [`Error::Csv`] for a missing or bad header, [`Error::Io`] for a read error.
pub fn from_reader<R: BufRead>(mut reader: R, path: impl AsRef<Path>) -> Result<CsvSamples<R>> {
    let path = path.as_ref().to_path_buf();
    let mut line = 0u64;
    let mut offset = 0u64;
    let mut raw = Vec::new();
    loop {
        raw.clear();
        let n = reader
            .read_until(b'\n', &mut raw)
            .map_err(|source| Error::Io {
                path: path.clone(),
                source,
            })?;
        let header_err = |reason: String| Error::Csv {
            path: path.clone(),
            line: line + 1,
            byte_offset: offset,
            column: "header".into(),
            reason,
        };
        if n == 0 {
            return Err(header_err("no header line (the file is empty)".into()));
        }
        let text = std::str::from_utf8(&raw)
            .map_err(|e| header_err(format!("not UTF-8 text: {e}")))?
            .trim();
        if text.is_empty() || text.starts_with('#') {
            line += 1;
            offset += n as u64;
            continue;
        }
        let names: Vec<String> = text
            .split(',')
            .map(|s| unquote(s).to_ascii_lowercase())
            .collect();
        let find = |alts: &[&str]| names.iter().position(|n| alts.contains(&n.as_str()));
        let t = find(&["t_s", "t", "time_s"])
            .ok_or_else(|| header_err("no time column (`t_s`)".into()))?;
        let loads: Vec<(usize, LoadColumn)> = [
            (&["n_z", "n_z_g"][..], LoadColumn::NZ),
            (&["a_z_flu_mps2"][..], LoadColumn::AzFlu),
            (&["a_z_frd_mps2"][..], LoadColumn::AzFrd),
            (&["zacc_mg", "zacc_mg_frd"][..], LoadColumn::ZaccMilliG),
        ]
        .iter()
        .filter_map(|(alts, k)| find(alts).map(|i| (i, *k)))
        .collect();
        let load = match loads.as_slice() {
            [one] => *one,
            [] => {
                return Err(header_err(
                    "no load column: give one of `n_z`, `a_z_flu_mps2`, `a_z_frd_mps2`, \
                     `zacc_mg`"
                        .into(),
                ));
            }
            many => {
                let list: Vec<&str> = many.iter().map(|(_, k)| k.name()).collect();
                return Err(header_err(format!(
                    "more than one load column ({}); keep one",
                    list.join(", ")
                )));
            }
        };
        let airspeed = find(&["airspeed_mps", "airspeed"]);
        let wing = match (find(&["wing_released"]), find(&["wing_all_locked"])) {
            (Some(r), Some(l)) => Some((r, l)),
            (None, None) => None,
            _ => {
                return Err(header_err(
                    "give both `wing_released` and `wing_all_locked`, or neither".into(),
                ));
            }
        };
        line += 1;
        offset += n as u64;
        return Ok(CsvSamples {
            reader,
            path,
            line,
            offset,
            cols: Columns {
                t,
                load,
                airspeed,
                wing,
                names,
            },
            buf: String::new(),
            raw,
        });
    }
}

impl<R> CsvSamples<R> {
    /// Bytes consumed so far (for progress).
    #[must_use]
    pub fn bytes_read(&self) -> u64 {
        self.offset
    }

    fn err(&self, line: u64, offset: u64, column: usize, reason: String) -> Error {
        Error::Csv {
            path: self.path.clone(),
            line,
            byte_offset: offset,
            column: self
                .cols
                .names
                .get(column)
                .cloned()
                .unwrap_or_else(|| format!("#{}", column + 1)),
            reason,
        }
    }

    fn parse_line(&self, line: u64, offset: u64) -> Result<Option<CsvRecord>> {
        let text = self.buf.trim();
        if text.is_empty() || text.starts_with('#') {
            return Ok(None);
        }
        let fields: Vec<&str> = text.split(',').map(unquote).collect();
        let get = |i: usize| -> Result<&str> {
            fields.get(i).copied().ok_or_else(|| {
                self.err(
                    line,
                    offset,
                    i,
                    format!(
                        "missing: the line has {} fields, the header {}",
                        fields.len(),
                        self.cols.names.len()
                    ),
                )
            })
        };
        let num = |i: usize| -> Result<f64> {
            let s = get(i)?;
            let v: f64 = s
                .parse()
                .map_err(|_| self.err(line, offset, i, format!("`{s}` is not a number")))?;
            if v.is_finite() {
                Ok(v)
            } else {
                Err(self.err(line, offset, i, format!("`{s}` is not a finite number")))
            }
        };
        let flag = |i: usize| -> Result<Option<bool>> {
            match get(i)?.to_ascii_lowercase().as_str() {
                "" => Ok(None),
                "1" | "true" | "yes" => Ok(Some(true)),
                "0" | "false" | "no" => Ok(Some(false)),
                other => Err(self.err(
                    line,
                    offset,
                    i,
                    format!("`{other}` is not a flag (0/1/true/false)"),
                )),
            }
        };
        let t_s = num(self.cols.t)?;
        let (li, lk) = self.cols.load;
        let n_z_raw = lk.to_n_z(num(li)?);
        let airspeed_mps = match self.cols.airspeed {
            Some(i) if !get(i)?.is_empty() => Some(num(i)?),
            _ => None,
        };
        let wing = match self.cols.wing {
            Some((r, l)) => match (flag(r)?, flag(l)?) {
                (Some(released), Some(all_locked)) => Some(WingState {
                    released,
                    all_locked,
                }),
                (None, None) => None,
                (None, Some(_)) => {
                    return Err(self.err(
                        line,
                        offset,
                        r,
                        "empty while `wing_all_locked` is set".into(),
                    ));
                }
                (Some(_), None) => {
                    return Err(self.err(
                        line,
                        offset,
                        l,
                        "empty while `wing_released` is set".into(),
                    ));
                }
            },
            None => None,
        };
        Ok(Some(CsvRecord {
            sample: LoadSample {
                t_s,
                n_z_raw,
                airspeed_mps,
            },
            wing,
            line,
        }))
    }
}

impl<R: BufRead> Iterator for CsvSamples<R> {
    type Item = Result<CsvRecord>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            self.raw.clear();
            let n = match self.reader.read_until(b'\n', &mut self.raw) {
                Ok(0) => return None,
                Ok(n) => n,
                Err(source) => {
                    return Some(Err(Error::Io {
                        path: self.path.clone(),
                        source,
                    }));
                }
            };
            let line = self.line + 1;
            let offset = self.offset;
            self.line = line;
            self.offset += n as u64;
            self.buf.clear();
            match std::str::from_utf8(&self.raw) {
                Ok(s) => self.buf.push_str(s),
                Err(e) => {
                    return Some(Err(Error::Csv {
                        path: self.path.clone(),
                        line,
                        byte_offset: offset,
                        column: "line".into(),
                        reason: format!("not UTF-8 text: {e}"),
                    }));
                }
            }
            match self.parse_line(line, offset) {
                Ok(None) => continue,
                Ok(Some(r)) => return Some(Ok(r)),
                Err(e) => return Some(Err(e)),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(text: &str) -> Result<Vec<Result<CsvRecord>>> {
        Ok(from_reader(text.as_bytes(), "mem.csv")?.collect())
    }

    #[test]
    fn reads_columns_and_conversions() {
        let rows = read("# comment\nt_s,zacc_mg,airspeed_mps\n0.0,-1000,15\n0.1,-2500,\n").unwrap();
        let r: Vec<CsvRecord> = rows.into_iter().map(|r| r.unwrap()).collect();
        assert_eq!(r.len(), 2);
        assert_eq!(r[0].sample.n_z_raw, 1.0);
        assert_eq!(r[0].sample.airspeed_mps, Some(15.0));
        assert_eq!(r[0].line, 3);
        assert_eq!(r[1].sample.n_z_raw, 2.5);
        assert_eq!(r[1].sample.airspeed_mps, None);
        let rows = read("extra,T_S,a_z_frd_mps2\nx,1.5,-9.80665\n").unwrap();
        assert_eq!(rows[0].as_ref().unwrap().sample.n_z_raw, 1.0);
    }

    #[test]
    fn bad_value_names_line_offset_and_column_and_reading_goes_on() {
        let text = "t_s,n_z\n0.0,1.0\n0.1,abc\n0.2,1.2\n";
        let rows = read(text).unwrap();
        assert_eq!(rows.len(), 3);
        let e = rows[1].as_ref().unwrap_err().to_string();
        assert!(
            e.contains("mem.csv:3") && e.contains("byte 16") && e.contains("`n_z`"),
            "{e}"
        );
        assert_eq!(rows[2].as_ref().unwrap().sample.n_z_raw, 1.2);
    }

    #[test]
    fn header_errors() {
        for (text, want) in [
            ("", "empty"),
            ("t_s,foo\n", "no load column"),
            ("n_z\n", "no time column"),
            ("t_s,n_z,zacc_mg\n", "more than one"),
            ("t_s,n_z,wing_released\n", "both"),
        ] {
            let e = read(text).unwrap_err().to_string();
            assert!(e.contains(want), "{text:?}: {e}");
        }
    }

    #[test]
    fn short_line_and_wing_flags() {
        let rows =
            read("t_s,n_z,wing_released,wing_all_locked\n0,1,1,0\n1,1,,\n2,1\n3,1,maybe,1\n")
                .unwrap();
        assert_eq!(
            rows[0].as_ref().unwrap().wing,
            Some(WingState {
                released: true,
                all_locked: false
            })
        );
        assert_eq!(rows[1].as_ref().unwrap().wing, None);
        let e = rows[2].as_ref().unwrap_err().to_string();
        assert!(e.contains("missing") && e.contains("wing_released"), "{e}");
        let e = rows[3].as_ref().unwrap_err().to_string();
        assert!(e.contains("maybe"), "{e}");
    }
}
