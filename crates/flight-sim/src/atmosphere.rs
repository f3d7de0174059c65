//! International Standard Atmosphere (ISO 2533 / ICAO Doc 7488), troposphere only, on Earth.
//!
//! The paper's flight test (section 5) is flown on Earth, so the flight model uses the Earth ISA,
//! not a Martian atmosphere. Heights above 11 000 m are clamped to the tropopause (the simulated
//! UAV never gets there).

/// Standard gravity, m/s^2 (ISO 80000-3; also ArduPilot's `GRAVITY_MSS`).
pub const G0: f64 = 9.80665;
/// Sea-level standard pressure, Pa (ISA).
pub const P0: f64 = 101_325.0;
/// Sea-level standard temperature, K (ISA).
pub const T0: f64 = 288.15;
/// Specific gas constant of dry air, J/(kg K) (ISA).
pub const R_AIR: f64 = 287.052_87;
/// Troposphere temperature lapse rate, K/m (ISA).
pub const LAPSE: f64 = 0.0065;
/// Sea-level standard density, kg/m^3 (ISA: P0 / (R_AIR T0)).
pub const RHO0: f64 = P0 / (R_AIR * T0);
/// Tropopause geopotential height, m (ISA).
pub const H_TROPOPAUSE: f64 = 11_000.0;

/// The air at one altitude.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Air {
    /// Static pressure, Pa.
    pub pressure: f64,
    /// Static temperature, K.
    pub temperature: f64,
    /// Density, kg/m^3.
    pub density: f64,
}

/// ISA conditions at `altitude_amsl` metres above mean sea level, with `temperature_offset` K
/// added to the standard temperature (an ISA+dT day; the pressure profile stays standard, the
/// density follows from the gas law, as in the usual ISA+dT convention).
pub fn isa(altitude_amsl: f64, temperature_offset: f64) -> Air {
    let h = altitude_amsl.clamp(-2_000.0, H_TROPOPAUSE);
    let t_std = T0 - LAPSE * h;
    let pressure = P0 * (t_std / T0).powf(G0 / (R_AIR * LAPSE));
    let temperature = t_std + temperature_offset;
    Air {
        pressure,
        temperature,
        density: pressure / (R_AIR * temperature),
    }
}

/// Pressure altitude, m: the ISA altitude at which the standard pressure equals `pressure` Pa.
pub fn pressure_altitude(pressure: f64) -> f64 {
    let ratio = (pressure.max(1.0) / P0).powf(R_AIR * LAPSE / G0);
    (T0 / LAPSE) * (1.0 - ratio)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sea_level_matches_the_standard() {
        let a = isa(0.0, 0.0);
        assert!((a.pressure - 101_325.0).abs() < 1e-6);
        assert!((a.density - 1.225).abs() < 1e-3);
    }

    #[test]
    fn one_kilometre_matches_the_isa_table() {
        // ICAO standard atmosphere table at 1000 m: 89 874.6 Pa, 281.65 K, 1.111 64 kg/m^3.
        let a = isa(1000.0, 0.0);
        assert!((a.pressure - 89_874.6).abs() < 5.0, "{}", a.pressure);
        assert!((a.temperature - 281.65).abs() < 1e-9);
        assert!((a.density - 1.111_64).abs() < 1e-3, "{}", a.density);
    }

    #[test]
    fn pressure_altitude_inverts_isa() {
        for h in [-100.0, 0.0, 35.0, 584.0, 3000.0] {
            let p = isa(h, 0.0).pressure;
            assert!((pressure_altitude(p) - h).abs() < 1e-6, "{h}");
        }
    }
}
