//! Faults the rig emulator injects (`testbed rig-emulator --fault SPEC`).

use std::fmt;

use crate::scenario::JOINTS;

/// One injected fault. Times are seconds since the session began (the
/// emulator received the host's first datagram).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum InjectedFault {
    /// `loss=P`: each datagram, in and out, is dropped with probability P %.
    Loss {
        /// Percent, 0–100.
        percent: f64,
    },
    /// `latency=MS`: every datagram the emulator sends leaves MS ms late.
    Latency {
        /// Added delay, s.
        secs: f64,
    },
    /// `freeze=JOINT@T`: the joint's encoder repeats its reading at T.
    Freeze {
        /// 0 hip, 1 knee.
        joint: usize,
        /// From, s.
        at: f64,
    },
    /// `angle=JOINT:RAD@T`: the joint's encoder reads RAD from T on.
    Angle {
        /// 0 hip, 1 knee.
        joint: usize,
        /// The angle reported, rad.
        value: f64,
        /// From, s.
        at: f64,
    },
    /// `velocity=JOINT:RAD_S@T`: the joint's velocity sensor reads RAD_S
    /// from T, whatever the joint does (a velocity that lies).
    Velocity {
        /// 0 hip, 1 knee.
        joint: usize,
        /// The velocity reported, rad/s.
        value: f64,
        /// From, s.
        at: f64,
    },
    /// `nan=JOINT@T`: the joint's encoder and velocity read NaN from T (a
    /// broken sensor cable, a firmware fault).
    Nan {
        /// 0 hip, 1 knee.
        joint: usize,
        /// From, s.
        at: f64,
    },
    /// `estop@T`: the e-stop is pressed at T (drives lose power).
    EStop {
        /// From, s.
        at: f64,
    },
    /// `drive-fault@T`: the drives fault at T (and disable).
    DriveFault {
        /// From, s.
        at: f64,
    },
    /// `silent@T`: from T the emulator sends nothing (it still listens).
    Silent {
        /// From, s.
        at: f64,
    },
    /// `absent=strap|foot`: the rig has no strap (τHR) or no foot (Fz)
    /// sensors, and says so in its status (bit 7 or 8) from the start.
    Absent {
        /// 0 the strap sensors, 1 the foot sensor.
        sensor: usize,
    },
    /// `enable-delay=MS`: the drives report enabled (and apply torque) only
    /// MS ms after the host first asks for them (a drive's enable sequence).
    EnableDelay {
        /// The delay, s.
        secs: f64,
    },
}

impl fmt::Display for InjectedFault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            InjectedFault::Loss { percent } => write!(f, "loss={percent}%"),
            InjectedFault::Latency { secs } => write!(f, "latency={}ms", secs * 1e3),
            InjectedFault::Freeze { joint, at } => write!(f, "freeze={}@{at}", JOINTS[joint]),
            InjectedFault::Angle { joint, value, at } => {
                write!(f, "angle={}:{value}@{at}", JOINTS[joint])
            }
            InjectedFault::Nan { joint, at } => write!(f, "nan={}@{at}", JOINTS[joint]),
            InjectedFault::Velocity { joint, value, at } => {
                write!(f, "velocity={}:{value}@{at}", JOINTS[joint])
            }
            InjectedFault::EStop { at } => write!(f, "estop@{at}"),
            InjectedFault::DriveFault { at } => write!(f, "drive-fault@{at}"),
            InjectedFault::Silent { at } => write!(f, "silent@{at}"),
            InjectedFault::EnableDelay { secs } => write!(f, "enable-delay={}ms", secs * 1e3),
            InjectedFault::Absent { sensor } => write!(f, "absent={}", ["strap", "foot"][sensor]),
        }
    }
}

/// The forms `--fault` takes, for error messages.
pub const FAULT_FORMS: &str = "loss=PERCENT, latency=MS, enable-delay=MS, absent=strap|foot, freeze=JOINT@T, angle=JOINT:RAD@T, velocity=JOINT:RAD_S@T, nan=JOINT@T, estop@T, drive-fault@T, silent@T (JOINT hip or knee, T s into the session)";

fn number(what: &str, text: &str) -> Result<f64, String> {
    match text.trim().parse::<f64>() {
        Ok(x) if x.is_finite() => Ok(x),
        _ => Err(format!("{what} must be a finite number, got {text:?}")),
    }
}

fn time(text: &str) -> Result<f64, String> {
    let t = number("the time after @", text.trim_end_matches('s'))?;
    if t < 0.0 {
        return Err(format!("the time after @ must be >= 0 s, got {t}"));
    }
    Ok(t)
}

fn joint(text: &str) -> Result<usize, String> {
    JOINTS
        .iter()
        .position(|j| *j == text.trim())
        .ok_or_else(|| format!("the joint must be hip or knee, got {text:?}"))
}

impl std::str::FromStr for InjectedFault {
    type Err = String;

    /// Parses one `--fault` value ([`FAULT_FORMS`]).
    fn from_str(spec: &str) -> Result<Self, String> {
        let bad = |why: String| format!("--fault {spec}: {why}; forms: {FAULT_FORMS}");
        let (name, rest) = match spec.split_once(['=', '@']) {
            Some((n, _)) => (n, &spec[n.len()..]),
            None => return Err(bad("no value".into())),
        };
        let at = |rest: &str| -> Result<f64, String> {
            rest.strip_prefix('@')
                .ok_or_else(|| "expected @T".to_string())
                .and_then(time)
        };
        let fault = match name {
            "absent" => {
                let v = rest.strip_prefix('=').unwrap_or(rest).trim();
                let sensor = ["strap", "foot"]
                    .iter()
                    .position(|x| *x == v)
                    .ok_or_else(|| bad(format!("the sensor must be strap or foot, got {v:?}")))?;
                InjectedFault::Absent { sensor }
            }
            "loss" => {
                let v = rest.strip_prefix('=').unwrap_or(rest).trim_end_matches('%');
                let percent = number("the loss", v).map_err(bad)?;
                if !(0.0..=100.0).contains(&percent) {
                    return Err(bad(format!("the loss must be 0-100 %, got {percent}")));
                }
                InjectedFault::Loss { percent }
            }
            "latency" | "enable-delay" => {
                let v = rest
                    .strip_prefix('=')
                    .unwrap_or(rest)
                    .trim_end_matches("ms");
                let ms = number(&format!("the {name} (ms)"), v).map_err(bad)?;
                if !(0.0..=10_000.0).contains(&ms) {
                    return Err(bad(format!("the {name} must be 0-10000 ms, got {ms}")));
                }
                let secs = ms * 1e-3;
                if name == "latency" {
                    InjectedFault::Latency { secs }
                } else {
                    InjectedFault::EnableDelay { secs }
                }
            }
            "freeze" | "nan" => {
                let (j, t) = rest
                    .strip_prefix('=')
                    .and_then(|r| r.split_once('@'))
                    .ok_or_else(|| bad(format!("expected {name}=JOINT@T")))?;
                let (joint, at) = (joint(j).map_err(bad)?, time(t).map_err(bad)?);
                if name == "freeze" {
                    InjectedFault::Freeze { joint, at }
                } else {
                    InjectedFault::Nan { joint, at }
                }
            }
            "angle" | "velocity" => {
                let form = if name == "angle" {
                    "expected angle=JOINT:RAD@T"
                } else {
                    "expected velocity=JOINT:RAD_S@T"
                };
                let (jv, t) = rest
                    .strip_prefix('=')
                    .and_then(|r| r.split_once('@'))
                    .ok_or_else(|| bad(form.into()))?;
                let (j, v) = jv.split_once(':').ok_or_else(|| bad(form.into()))?;
                let (joint, at) = (joint(j).map_err(bad)?, time(t).map_err(bad)?);
                if name == "angle" {
                    let value = number("the angle (rad)", v).map_err(bad)?;
                    InjectedFault::Angle { joint, value, at }
                } else {
                    let value = number("the velocity (rad/s)", v).map_err(bad)?;
                    InjectedFault::Velocity { joint, value, at }
                }
            }
            "estop" => InjectedFault::EStop {
                at: at(rest).map_err(bad)?,
            },
            "drive-fault" => InjectedFault::DriveFault {
                at: at(rest).map_err(bad)?,
            },
            "silent" => InjectedFault::Silent {
                at: at(rest).map_err(bad)?,
            },
            other => return Err(bad(format!("unknown fault {other:?}"))),
        };
        Ok(fault)
    }
}
