//! The FMI 2.0 co-simulation C API over the same [`Instance`] (an FMU exported with
//! `fmi_version="2.0"`): `fmi2SetupExperiment` gives the experiment that
//! `fmi3EnterInitializationMode` takes at once; the rest maps one to one.

use super::{c_str, err, inst, log_direct, slice, with, Handle, Instance, Log, Logger2, OK};
use std::ffi::{c_char, c_void, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};

/// fmi2CallbackFunctions
#[repr(C)]
pub struct Callbacks {
    logger: Logger2,
    allocate: *mut c_void,
    free: *mut c_void,
    step_finished: *mut c_void,
    env: *mut c_void,
}

/// A `file:` URI's path, percent-decoded (FMI 2.0 passes the resources folder as a URI).
fn uri_path(uri: &str) -> String {
    let p = uri.strip_prefix("file://").or_else(|| uri.strip_prefix("file:")).unwrap_or(uri);
    let b = p.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' && i + 2 < b.len() {
            let hex = |x: u8| (x as char).to_digit(16);
            if let (Some(hi), Some(lo)) = (hex(b[i + 1]), hex(b[i + 2])) {
                out.push((hi * 16 + lo) as u8);
                i += 3;
                continue;
            }
        }
        out.push(b[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

#[no_mangle]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

#[no_mangle]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

/// # Safety
/// FMI 2.0 `fmi2Instantiate`; only co-simulation (fmuType 1) is provided.
#[no_mangle]
pub unsafe extern "C" fn fmi2Instantiate(
    instance_name: *const c_char,
    fmu_type: i32,
    guid: *const c_char,
    resource_location: *const c_char,
    callbacks: *const Callbacks,
    _visible: i32,
    logging_on: i32,
) -> *mut c_void {
    let (logger, env) =
        if callbacks.is_null() { (None, std::ptr::null_mut()) } else { ((*callbacks).logger, (*callbacks).env) };
    let r = catch_unwind(AssertUnwindSafe(|| {
        if fmu_type != 1 {
            return Err("fmuType: allowed fmi2CoSimulation (1); this FMU has no model exchange".to_string());
        }
        let Some(res) = c_str(resource_location) else {
            return Err("fmuResourceLocation is missing: the FMU's resources/ folder holds its model".to_string());
        };
        Instance::from_resources(&uri_path(res), c_str(guid))
    }));
    match r {
        Ok(Ok(i)) => {
            let mut h = Handle::new(Some(i), env, Log::V2(logger), c_str(instance_name).unwrap_or("empt"));
            h.log_on = logging_on != 0;
            Box::into_raw(Box::new(h)) as *mut c_void
        }
        Ok(Err(msg)) => {
            log_direct(Log::V2(logger), env, &format!("fmi2Instantiate: {msg}"));
            std::ptr::null_mut()
        }
        Err(_) => {
            log_direct(Log::V2(logger), env, "fmi2Instantiate: internal error");
            std::ptr::null_mut()
        }
    }
}

/// # Safety
/// `c` is null or from `fmi2Instantiate`, not yet freed.
#[no_mangle]
pub unsafe extern "C" fn fmi2FreeInstance(c: *mut c_void) {
    if !c.is_null() {
        let _ = catch_unwind(AssertUnwindSafe(|| drop(Box::from_raw(c as *mut Handle))));
    }
}

/// # Safety
/// FMI 2.0.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetDebugLogging(c: *mut c_void, on: i32, _n: usize, _cats: *const *const c_char) -> i32 {
    with(c, "fmi2SetDebugLogging", |h| {
        h.log_on = on != 0;
        Ok(OK)
    })
}

/// # Safety
/// FMI 2.0.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetupExperiment(
    c: *mut c_void,
    tolerance_defined: i32,
    tolerance: f64,
    start: f64,
    stop_defined: i32,
    stop: f64,
) -> i32 {
    with(c, "fmi2SetupExperiment", |h| {
        h.setup = ((tolerance_defined != 0).then_some(tolerance), start, (stop_defined != 0).then_some(stop));
        Ok(OK)
    })
}

/// # Safety
/// FMI 2.0.
#[no_mangle]
pub unsafe extern "C" fn fmi2EnterInitializationMode(c: *mut c_void) -> i32 {
    with(c, "fmi2EnterInitializationMode", |h| {
        let (tol, start, stop) = h.setup;
        inst(h)?.enter_initialization(tol, start, stop)?;
        Ok(OK)
    })
}

/// # Safety
/// FMI 2.0.
#[no_mangle]
pub unsafe extern "C" fn fmi2ExitInitializationMode(c: *mut c_void) -> i32 {
    with(c, "fmi2ExitInitializationMode", |h| {
        inst(h)?.exit_initialization()?;
        Ok(OK)
    })
}

/// # Safety
/// FMI 2.0.
#[no_mangle]
pub unsafe extern "C" fn fmi2Terminate(c: *mut c_void) -> i32 {
    with(c, "fmi2Terminate", |h| {
        inst(h)?.terminate();
        Ok(OK)
    })
}

/// # Safety
/// FMI 2.0.
#[no_mangle]
pub unsafe extern "C" fn fmi2Reset(c: *mut c_void) -> i32 {
    with(c, "fmi2Reset", |h| {
        inst(h)?.reset();
        Ok(OK)
    })
}

/// # Safety
/// FMI 2.0: `vr` and `value` hold `n` entries.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetReal(c: *mut c_void, vr: *const u32, n: usize, value: *mut f64) -> i32 {
    with(c, "fmi2GetReal", |h| {
        let i = inst(h)?;
        for (k, &r) in slice(vr, n).iter().enumerate() {
            *value.add(k) = i.get_f64(r)?;
        }
        Ok(OK)
    })
}

/// # Safety
/// FMI 2.0: `vr` and `value` hold `n` entries.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetReal(c: *mut c_void, vr: *const u32, n: usize, value: *const f64) -> i32 {
    with(c, "fmi2SetReal", |h| {
        let i = inst(h)?;
        for (&r, &v) in slice(vr, n).iter().zip(slice(value, n)) {
            i.set_f64(r, v)?;
        }
        Ok(OK)
    })
}

/// # Safety
/// FMI 2.0: `vr` and `value` hold `n` entries; the strings stay valid until the next call.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetString(c: *mut c_void, vr: *const u32, n: usize, value: *mut *const c_char) -> i32 {
    with(c, "fmi2GetString", |h| {
        if n > 1 {
            return Err("one String value reference at a time".into());
        }
        for &r in slice(vr, n) {
            let s = inst(h)?.get_string(r)?.to_string();
            h.string = CString::new(s).map_err(err)?;
            *value = h.string.as_ptr();
        }
        Ok(OK)
    })
}

/// # Safety
/// FMI 2.0: `vr` and `value` hold `n` entries.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetString(c: *mut c_void, vr: *const u32, n: usize, value: *const *const c_char) -> i32 {
    with(c, "fmi2SetString", |h| {
        for (&r, &p) in slice(vr, n).iter().zip(slice(value, n)) {
            let s = c_str(p).ok_or("a null or non-UTF-8 string")?;
            inst(h)?.set_string(r, s)?;
        }
        Ok(OK)
    })
}

/// # Safety
/// FMI 2.0.
#[no_mangle]
pub unsafe extern "C" fn fmi2DoStep(c: *mut c_void, t: f64, h_step: f64, _no_set_prior: i32) -> i32 {
    with(c, "fmi2DoStep", |h| {
        inst(h)?.do_step(t, h_step)?;
        Ok(OK)
    })
}

/// An FMI 2.0 function this FMU does not provide: `fmi2Error`, logged (arguments not read).
macro_rules! unsupported2 {
    ($($name:ident),* $(,)?) => {$(
        /// # Safety
        /// FMI 2.0 (not provided by this FMU: returns fmi2Error).
        #[no_mangle]
        pub unsafe extern "C" fn $name(c: *mut c_void) -> i32 {
            with(c, stringify!($name), |_| {
                Err("not provided by this co-simulation FMU (docs/fmi.md)".into())
            })
        }
    )*};
}

unsupported2!(
    fmi2CancelStep,
    fmi2DeSerializeFMUstate,
    fmi2FreeFMUstate,
    fmi2GetBoolean,
    fmi2GetBooleanStatus,
    fmi2GetDirectionalDerivative,
    fmi2GetFMUstate,
    fmi2GetInteger,
    fmi2GetIntegerStatus,
    fmi2GetRealOutputDerivatives,
    fmi2GetRealStatus,
    fmi2GetStatus,
    fmi2GetStringStatus,
    fmi2SerializeFMUstate,
    fmi2SerializedFMUstateSize,
    fmi2SetBoolean,
    fmi2SetFMUstate,
    fmi2SetInteger,
    fmi2SetRealInputDerivatives,
);

#[cfg(test)]
mod tests {
    #[test]
    fn uri_paths_are_decoded() {
        assert_eq!(super::uri_path("file:///tmp/a%20b/resources"), "/tmp/a b/resources");
        assert_eq!(super::uri_path("file:/tmp/x"), "/tmp/x");
        assert_eq!(super::uri_path("/tmp/x%2"), "/tmp/x%2");
    }
}
