//! Geoid heights for the NavSatFix altitude.
//!
//! MAVROS converts GLOBAL_POSITION_INT's altitude above mean sea level to the height above the
//! WGS-84 ellipsoid that `sensor_msgs/NavSatFix` specifies, adding the EGM96 geoid undulation N
//! from GeographicLib's `egm96-5` grid (cubic interpolation): `h = H_amsl + N`.
//! No geoid grid is installable on this project's machines (Debian has GeographicLib but not its
//! geoid data; `geographiclib-get-geoids` downloads it from the internet), so:
//! - by default ([`AltitudeReference::Amsl`]) NavSatFix.altitude is the AMSL altitude unchanged:
//!   it differs from MAVROS by exactly -N (N between about -107 m and +86 m world-wide; e.g.
//!   +47 m in central Europe, -30 m in California);
//! - with a GeographicLib geoid file (`.pgm`, e.g. `/usr/share/GeographicLib/geoids/egm96-5.pgm`
//!   installed by hand) [`GeoidGrid`] gives N by bilinear interpolation of the grid, which
//!   differs from GeographicLib's cubic interpolation by centimetres on the 5' grid.

use std::path::{Path, PathBuf};

/// Geoid grid in GeographicLib's PGM format: 16-bit big-endian samples, `N = offset + scale *
/// value` [m], rows from latitude +90 to -90, columns from longitude 0 eastwards.
#[derive(Debug, Clone)]
pub struct GeoidGrid {
    width: usize,
    height: usize,
    offset: f64,
    scale: f64,
    data: Vec<u16>,
}

/// A geoid file that could not be used.
#[derive(Debug, thiserror::Error)]
pub enum GeoidError {
    /// Read failure.
    #[error("geoid file {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// Not a GeographicLib PGM geoid file.
    #[error("geoid file {path}: {reason}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What was wrong.
        reason: String,
    },
}

impl GeoidGrid {
    /// Reads a GeographicLib `.pgm` geoid file.
    pub fn from_pgm(path: &Path) -> Result<GeoidGrid, GeoidError> {
        let bytes = std::fs::read(path).map_err(|source| GeoidError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse_pgm(&bytes).map_err(|reason| GeoidError::Format {
            path: path.to_path_buf(),
            reason,
        })
    }

    /// Parses the contents of a GeographicLib `.pgm` geoid file.
    pub fn parse_pgm(bytes: &[u8]) -> Result<GeoidGrid, String> {
        let mut pos = 0usize;
        let mut tokens: Vec<String> = Vec::new();
        let (mut offset, mut scale) = (None, None);
        while tokens.len() < 4 {
            // Skip whitespace and comments, collecting "# Offset" and "# Scale".
            while pos < bytes.len() && bytes[pos].is_ascii_whitespace() {
                pos += 1;
            }
            if pos >= bytes.len() {
                return Err("header ends early".into());
            }
            if bytes[pos] == b'#' {
                let end = bytes[pos..]
                    .iter()
                    .position(|&b| b == b'\n')
                    .map_or(bytes.len(), |e| pos + e);
                let line = String::from_utf8_lossy(&bytes[pos + 1..end])
                    .trim()
                    .to_string();
                let mut it = line.split_whitespace();
                match (it.next(), it.next().and_then(|v| v.parse::<f64>().ok())) {
                    (Some("Offset"), Some(v)) => offset = Some(v),
                    (Some("Scale"), Some(v)) => scale = Some(v),
                    _ => {}
                }
                pos = end;
                continue;
            }
            let start = pos;
            while pos < bytes.len() && !bytes[pos].is_ascii_whitespace() {
                pos += 1;
            }
            tokens.push(String::from_utf8_lossy(&bytes[start..pos]).to_string());
        }
        pos += 1; // the single whitespace byte after maxval
        if tokens[0] != "P5" {
            return Err(format!("magic is {:?}, expected P5", tokens[0]));
        }
        let num = |i: usize, what: &str| {
            tokens[i]
                .parse::<usize>()
                .map_err(|_| format!("{what} {:?} is not a number", tokens[i]))
        };
        let (width, height, maxval) = (num(1, "width")?, num(2, "height")?, num(3, "maxval")?);
        if maxval != 65535 {
            return Err(format!("maxval {maxval}, expected 65535 (16-bit samples)"));
        }
        let offset = offset.ok_or("no \"# Offset\" comment in the header")?;
        let scale = scale.ok_or("no \"# Scale\" comment in the header")?;
        let need = width * height * 2;
        let body = bytes.get(pos..pos + need).ok_or_else(|| {
            format!(
                "{} sample bytes after the header, {width}x{height} needs {need}",
                bytes.len().saturating_sub(pos)
            )
        })?;
        if width < 2 || height < 2 {
            return Err(format!("grid {width}x{height} too small"));
        }
        let data = body
            .chunks_exact(2)
            .map(|c| u16::from_be_bytes([c[0], c[1]]))
            .collect();
        Ok(GeoidGrid {
            width,
            height,
            offset,
            scale,
            data,
        })
    }

    /// Geoid undulation N at (latitude, longitude) [deg] -> [m], bilinear.
    pub fn undulation(&self, lat_deg: f64, lon_deg: f64) -> f64 {
        let lat = lat_deg.clamp(-90.0, 90.0);
        let lon = lon_deg.rem_euclid(360.0);
        let fy = (90.0 - lat) / 180.0 * (self.height - 1) as f64;
        let fx = lon / 360.0 * self.width as f64;
        let (y0, x0) = (fy.floor() as usize, fx.floor() as usize);
        let (dy, dx) = (fy - y0 as f64, fx - x0 as f64);
        let y1 = (y0 + 1).min(self.height - 1);
        let (x0, x1) = (x0 % self.width, (x0 + 1) % self.width);
        let v =
            |y: usize, x: usize| self.offset + self.scale * self.data[y * self.width + x] as f64;
        let top = v(y0, x0) * (1.0 - dx) + v(y0, x1) * dx;
        let bottom = v(y1, x0) * (1.0 - dx) + v(y1, x1) * dx;
        top * (1.0 - dy) + bottom * dy
    }
}

/// What NavSatFix.altitude holds.
#[derive(Debug, Clone, Default)]
pub enum AltitudeReference {
    /// The autopilot's altitude above mean sea level, unchanged (default; see module docs).
    #[default]
    Amsl,
    /// Height above the WGS-84 ellipsoid: AMSL + N from the grid, as MAVROS.
    Ellipsoid(std::sync::Arc<GeoidGrid>),
}

impl AltitudeReference {
    /// Altitude to publish for an AMSL altitude [m] at (lat, lon) [deg].
    pub fn altitude(&self, amsl: f64, lat: f64, lon: f64) -> f64 {
        match self {
            AltitudeReference::Amsl => amsl,
            AltitudeReference::Ellipsoid(g) => amsl + g.undulation(lat, lon),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pgm_grid_interpolates() {
        // 4 x 3 grid: rows lat 90, 0, -90; columns lon 0, 90, 180, 270.
        let mut f = b"P5\n# Offset -100\n# Scale 0.01\n4 3\n65535\n".to_vec();
        let vals: [u16; 12] = [
            100, 100, 100, 100, 0, 10000, 20000, 10000, 5000, 5000, 5000, 5000,
        ];
        for v in vals {
            f.extend_from_slice(&v.to_be_bytes());
        }
        let g = GeoidGrid::parse_pgm(&f).unwrap();
        assert!((g.undulation(0.0, 90.0) - 0.0).abs() < 1e-9);
        assert!((g.undulation(0.0, 45.0) - (-50.0)).abs() < 1e-9);
        assert!((g.undulation(45.0, 0.0) - (-99.5)).abs() < 1e-9);
        assert!((g.undulation(0.0, -90.0) - 0.0).abs() < 1e-9);
        assert!(GeoidGrid::parse_pgm(b"P2\n1 1\n").is_err());
        assert!(GeoidGrid::parse_pgm(&f[..f.len() - 3]).is_err());
    }
}
