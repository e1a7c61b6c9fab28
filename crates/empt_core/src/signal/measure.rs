//! Realism helpers for simulated signals: sensor noise, ADC and encoder quantisation, PMSM
//! structural harmonics. Every random draw comes from a `Pcg64` seeded by the caller's `seed`,
//! so a run is reproducible.

use crate::error::SignalError;
use crate::signal::{check_finite, check_len, check_positive, invalid};
use rand_distr::{Distribution, Normal};
use rand_pcg::Pcg64;
use std::f64::consts::PI;

/// Mean square of `x`.
#[must_use]
pub fn power(x: &[f64]) -> f64 {
    if x.is_empty() {
        0.0
    } else {
        x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64
    }
}

/// Add white Gaussian noise of power `power(x) / 10^(snr_db/10)` to `x` in place.
///
/// `stream` selects an independent sequence for the same seed (e.g. one per phase).
///
/// # Errors
/// `NonFinite` input, `InvalidParameter` for a non-finite SNR.
pub fn add_white_noise_inplace(x: &mut [f64], snr_db: f64, seed: u64, stream: u64) -> Result<(), SignalError> {
    check_finite("x", x)?;
    if !snr_db.is_finite() {
        return Err(invalid("snr_db", snr_db, "finite (dB)"));
    }
    let sigma = (power(x) / 10f64.powf(snr_db / 10.0)).sqrt();
    let normal = Normal::new(0.0, 1.0).map_err(|_| invalid("snr_db", snr_db, "finite"))?;
    let mut rng =
        Pcg64::new(u128::from(seed), 0xa02b_dbf7_bb3c_0a7a_c28f_a16a_64ab_f96d_u128 ^ (u128::from(stream) << 1));
    for v in x.iter_mut() {
        *v += sigma * normal.sample(&mut rng);
    }
    Ok(())
}

/// Mid-tread ADC of `bits` bits over `[-full_scale, full_scale]`, clipping outside, in place.
/// Step `2 full_scale / 2^bits`.
///
/// # Errors
/// `InvalidParameter` for `bits` outside 1..=32 or a bad full scale; `NonFinite`.
pub fn quantize_adc_inplace(x: &mut [f64], bits: u32, full_scale: f64) -> Result<(), SignalError> {
    check_finite("x", x)?;
    if !(1..=32).contains(&bits) {
        return Err(invalid("bits", f64::from(bits), "1..=32"));
    }
    check_positive("full_scale", full_scale)?;
    let step = 2.0 * full_scale / 2f64.powi(bits as i32);
    let top = full_scale - step;
    for v in x.iter_mut() {
        *v = ((*v / step).round() * step).clamp(-full_scale, top);
    }
    Ok(())
}

/// Encoder with `ppr` counts per revolution: the angle as the counter reads it,
/// `floor(theta / (2 pi/ppr)) 2 pi/ppr`, in place.
///
/// # Errors
/// `InvalidParameter` for `ppr == 0`; `NonFinite`.
pub fn quantize_encoder_inplace(angle: &mut [f64], ppr: u32) -> Result<(), SignalError> {
    check_finite("angle", angle)?;
    if ppr == 0 {
        return Err(invalid("ppr", 0.0, ">= 1"));
    }
    let res = 2.0 * PI / f64::from(ppr);
    for v in angle.iter_mut() {
        *v = (*v / res).floor() * res;
    }
    Ok(())
}

/// Where injected machine harmonics live.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HarmonicFrame {
    /// A q-axis ripple `A cos(h theta_e + phi)` transformed to the phases: it reads at `h f_e`
    /// in the dq spectrum (at `(h -+ 1) f_e` in a phase current). This is where the pipeline
    /// zeroes its `machine_harmonics`.
    Dq,
    /// A positive-sequence phase harmonic `A cos(h (theta_e - k 2pi/3) + phi)` on phase k:
    /// at `h f_e` in a phase current, `(h - 1) f_e` in dq.
    Abc,
}

/// Add PMSM structural harmonics (orders `h` of `f_e`, 0-pk amplitudes, phases in rad) to
/// three phase currents, in place; `theta_e` is the electrical angle.
///
/// # Errors
/// `WrongLength` for mismatched lengths (of the currents, or of orders/amplitudes/phases),
/// `NonFinite`.
#[allow(clippy::too_many_arguments)]
pub fn inject_harmonics_inplace(
    a: &mut [f64],
    b: &mut [f64],
    c: &mut [f64],
    theta_e: &[f64],
    orders: &[f64],
    amplitudes: &[f64],
    phases: &[f64],
    frame: HarmonicFrame,
) -> Result<(), SignalError> {
    let n = theta_e.len();
    check_len("current[:, 0]", a, n)?;
    check_len("current[:, 1]", b, n)?;
    check_len("current[:, 2]", c, n)?;
    check_len("amplitudes", amplitudes, orders.len())?;
    check_len("phases", phases, orders.len())?;
    check_finite("angle", theta_e)?;
    check_finite("orders", orders)?;
    check_finite("amplitudes", amplitudes)?;
    check_finite("phases", phases)?;
    let sh = 2.0 * PI / 3.0;
    for i in 0..n {
        let th = theta_e[i];
        for ((&h, &amp), &ph) in orders.iter().zip(amplitudes).zip(phases) {
            match frame {
                HarmonicFrame::Dq => {
                    // i_q ripple r, i_d = 0: i_x = -r sin(th_x)
                    let r = amp * (h * th + ph).cos();
                    a[i] -= r * th.sin();
                    b[i] -= r * (th - sh).sin();
                    c[i] -= r * (th + sh).sin();
                }
                HarmonicFrame::Abc => {
                    a[i] += amp * (h * th + ph).cos();
                    b[i] += amp * (h * (th - sh) + ph).cos();
                    c[i] += amp * (h * (th + sh) + ph).cos();
                }
            }
        }
    }
    Ok(())
}
