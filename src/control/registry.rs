//! The controller registry: every controller a command can run, by name,
//! with a constructor and its own parameter table `[controller.NAME]`.
//!
//! The shipped controllers (TSC-LADRC, TSC, PID, zero) register through
//! [`Registry::register`] like any other ([`Registry::shipped`]); a crate
//! that depends on exo-testbed starts from that registry, registers its own
//! and hands it to `cli::main_with`, which installs it ([`Registry::install`])
//! for the whole process: from then on every command (`run`, `sweep`,
//! `study experiment`, `deploy`, ...) knows those names in `--controller`,
//! in `controllers = [...]` and in `--param controller.NAME.KEY=...`.

use std::collections::BTreeMap;
use std::sync::OnceLock;

use super::gains::{AanGains, LadrcGains, PidGains, TscGains};
use crate::model::TwoLinkParams;
use crate::scenario::{
    BadParam, ControllerName, ControllerParams, NoParams, Scenario, ScenarioError, Tunable,
};

use super::{
    AanRbfParams, Controller, Leso, Pid, Tsc, TscAanRbf, TscLadrc, TscLadrcAan, ZeroTorque,
};

/// What a constructor is given besides its parameters.
#[derive(Debug, Clone, Copy)]
pub struct BuildContext {
    /// The sample time h, s (`[time] sample_time`).
    pub sample_time: f64,
    /// The torque limits `[hip, knee]`, N·m (the URDF's efforts): the
    /// controller saturates its command at these.
    pub effort_limits: [f64; 2],
    /// The controllers' nominal two-link model (eq. 3-5): the URDF's, or
    /// `[model] params`, with the limb and drive trains the scenario puts in
    /// it (`setup::nominal_model`).
    pub nominal: TwoLinkParams,
}

/// A registry that cannot take a controller.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RegistryError {
    /// The name breaks the rules of [`ControllerName::new`], or is `all`.
    #[error("`{0}` cannot name a controller: 1 to 40 of a-z, 0-9 and -, starting with a letter, and not `all`")]
    BadName(String),
    /// Two controllers with one name.
    #[error("a controller named `{0}` is registered already")]
    Duplicate(String),
    /// [`Registry::install`] after the process's registry was fixed.
    #[error("the process's controller registry is installed already (install it once, before any command runs)")]
    Installed,
}

type Build =
    dyn Fn(&BuildContext, &toml::Table) -> Result<Box<dyn Controller>, BadParam> + Send + Sync;
type Normalise = dyn Fn(&toml::Table) -> Result<toml::Table, BadParam> + Send + Sync;

/// One registered controller.
struct Entry {
    name: ControllerName,
    about: String,
    tracking: bool,
    tunables: Vec<Tunable>,
    normalise: Box<Normalise>,
    build: Box<Build>,
}

/// The controllers a process can run, in registration order.
pub struct Registry {
    entries: Vec<Entry>,
}

static INSTALLED: OnceLock<Registry> = OnceLock::new();

impl Registry {
    /// No controller at all.
    pub fn empty() -> Self {
        Self {
            entries: Vec::new(),
        }
    }

    /// The shipped controllers: `tsc-ladrc` (eq. 20), `tsc` (eq. 28), `pid`
    /// and `zero`, with `[controller.tsc-ladrc]`, `[controller.tsc]` and
    /// `[controller.pid]` as their tables.
    pub fn shipped() -> Self {
        let mut r = Self::empty();
        // Every test builds the registry: a name clash here fails them all.
        r.add_shipped()
            .expect("the shipped controllers' names are valid and distinct");
        r
    }

    /// Registers the shipped controllers ([`Registry::shipped`]).
    fn add_shipped(&mut self) -> Result<(), RegistryError> {
        self.register(
            ControllerName::TSC_LADRC.name(),
            "TSC-LADRC (eq. 20): model terms, LESO and PD feedback",
            |ctx: &BuildContext, g: LadrcGains| {
                Ok(Box::new(TscLadrc::new(
                    ctx.nominal,
                    g,
                    ctx.sample_time,
                    ctx.effort_limits,
                )))
            },
        )?;
        self.register(
            ControllerName::TSC.name(),
            "TSC (eq. 28): the same model terms with PID feedback",
            |ctx: &BuildContext, g: TscGains| {
                Ok(Box::new(Tsc::new(
                    ctx.nominal,
                    g,
                    ctx.sample_time,
                    ctx.effort_limits,
                )))
            },
        )?;
        self.register(
            ControllerName::PID.name(),
            "Plain joint PID, no model terms",
            |ctx: &BuildContext, g: PidGains| {
                Ok(Box::new(Pid::new(g, ctx.sample_time, ctx.effort_limits)))
            },
        )?;
        self.register(
            ControllerName::TSC_LADRC_AAN.name(),
            "TSC-LADRC with its observer bandwidth adapting to the patient (assist-as-needed)",
            |ctx: &BuildContext, g: AanGains| {
                let c = Leso::rate_bound();
                for i in 0..2 {
                    let bound = c * g.omega_min[i] * g.omega_min[i];
                    if g.rate_limit[i] > bound {
                        return Err(BadParam::new(
                            format!("rate_limit[{i}]"),
                            format!(
                                "{} rad/s² is over the LESO's stability bound c·omega_min² = {c:.4} × {}² = {bound:.2} rad/s² (docs/controllers.md)",
                                g.rate_limit[i], g.omega_min[i]
                            ),
                        ));
                    }
                }
                Ok(Box::new(TscLadrcAan::new(
                    ctx.nominal,
                    g,
                    ctx.sample_time,
                    ctx.effort_limits,
                )))
            },
        )?;
        self.register(
            ControllerName::TSC_AAN_RBF.name(),
            "TSC model terms, a compliant PD and an adaptive assistance model that forgets (assist-as-needed, Wolbrecht et al. 2008)",
            |ctx: &BuildContext, p: AanRbfParams| {
                Ok(Box::new(TscAanRbf::new(
                    ctx.nominal,
                    p,
                    ctx.sample_time,
                    ctx.effort_limits,
                )))
            },
        )?;
        self.register_passive(
            ControllerName::ZERO.name(),
            "Zero torque: the passive leg",
            |_: &BuildContext, _: NoParams| Ok(Box::new(ZeroTorque)),
        )?;
        Ok(())
    }

    /// Registers a tracking controller (one of `--controller all`): `build`
    /// makes it from the context and its parameters `P`, read from
    /// `[controller.NAME]` (absent keys at `P::default()`, unknown keys
    /// refused, then `P::check`). `about` is its one-line description in
    /// `--help`.
    pub fn register<P: ControllerParams>(
        &mut self,
        name: &str,
        about: &str,
        build: impl Fn(&BuildContext, P) -> Result<Box<dyn Controller>, BadParam>
            + Send
            + Sync
            + 'static,
    ) -> Result<&mut Self, RegistryError> {
        self.add(name, about, true, build)
    }

    /// [`Registry::register`], for a controller that tracks nothing (zero
    /// torque): selectable by name, left out of `--controller all`.
    pub fn register_passive<P: ControllerParams>(
        &mut self,
        name: &str,
        about: &str,
        build: impl Fn(&BuildContext, P) -> Result<Box<dyn Controller>, BadParam>
            + Send
            + Sync
            + 'static,
    ) -> Result<&mut Self, RegistryError> {
        self.add(name, about, false, build)
    }

    fn add<P: ControllerParams>(
        &mut self,
        name: &str,
        about: &str,
        tracking: bool,
        build: impl Fn(&BuildContext, P) -> Result<Box<dyn Controller>, BadParam>
            + Send
            + Sync
            + 'static,
    ) -> Result<&mut Self, RegistryError> {
        let name = ControllerName::new(name)
            .filter(|n| n.name() != "all")
            .ok_or_else(|| RegistryError::BadName(name.to_string()))?;
        if self.get(&name).is_some() {
            return Err(RegistryError::Duplicate(name.to_string()));
        }
        self.entries.push(Entry {
            name,
            about: about.to_string(),
            tracking,
            tunables: P::tunables(),
            normalise: Box::new(|table| Ok(to_table(&read::<P>(table)?))),
            build: Box::new(move |ctx, table| build(ctx, read::<P>(table)?)),
        });
        Ok(self)
    }

    fn get(&self, name: &ControllerName) -> Option<&Entry> {
        self.entries.iter().find(|e| &e.name == name)
    }

    /// What `testbed tune` may search of controller `name`
    /// ([`ControllerParams::tunables`]); `None` for no such controller.
    pub fn tunables(&self, name: &ControllerName) -> Option<&[Tunable]> {
        self.get(name).map(|e| e.tunables.as_slice())
    }

    /// Every registered name, in registration order.
    pub fn names(&self) -> Vec<ControllerName> {
        self.entries.iter().map(|e| e.name.clone()).collect()
    }

    /// The tracking controllers (`--controller all`), in registration order.
    pub fn tracking(&self) -> Vec<ControllerName> {
        self.entries
            .iter()
            .filter(|e| e.tracking)
            .map(|e| e.name.clone())
            .collect()
    }

    /// Each name with its one-line description, for `--help`.
    pub fn entries(&self) -> impl Iterator<Item = (&str, &str)> {
        self.entries
            .iter()
            .map(|e| (e.name.name(), e.about.as_str()))
    }

    /// The name `name` if it is registered, else an error listing those
    /// that are.
    pub fn lookup(&self, name: &str) -> Result<ControllerName, String> {
        self.entries
            .iter()
            .find(|e| e.name.name() == name)
            .map(|e| e.name.clone())
            .ok_or_else(|| format!("no controller named `{name}`; registered: {}", self.list()))
    }

    fn list(&self) -> String {
        self.entries
            .iter()
            .map(|e| e.name.name())
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// Checks the scenario's controllers against this registry and writes
    /// every registered controller's table in full: each name of
    /// `controllers` must be registered, each `[controller.NAME]` must name
    /// a registered controller and read as its parameters (unknown keys and
    /// arrays of the wrong length refused, ranges checked), and then holds
    /// every key, defaults filled in. Errors name the file and the dotted
    /// field (`controller.tsc-ladrc.omega_o[1]`).
    pub fn resolve(&self, sc: &mut Scenario) -> Result<(), ScenarioError> {
        for (i, name) in sc.controllers.iter().enumerate() {
            if self.get(name).is_none() {
                return Err(sc.located_err(
                    &format!("controllers[{i}]"),
                    format!("no controller named `{name}`; registered: {}", self.list()),
                ));
            }
        }
        if let Some(name) = sc
            .controller
            .keys()
            .find(|n| self.entries.iter().all(|e| e.name.name() != n.as_str()))
        {
            return Err(sc.located_err(
                &format!("controller.{name}"),
                format!("no controller named `{name}`; registered: {}", self.list()),
            ));
        }
        let mut tables = BTreeMap::new();
        for e in &self.entries {
            let given = sc
                .controller
                .get(e.name.name())
                .cloned()
                .unwrap_or_default();
            let table = (e.normalise)(&given)
                .map_err(|b| sc.located_err(&field(&e.name, &b.key), b.message))?;
            tables.insert(e.name.name().to_string(), table);
        }
        sc.controller = tables;
        Ok(())
    }

    /// Builds the controller `name` from `sc`'s table for it (see
    /// [`Registry::resolve`]) and the context: a controller is given its
    /// own table and what the context holds, never the whole scenario (its
    /// `[rig]`, its plant, the other controllers' gains).
    pub fn build(
        &self,
        name: &ControllerName,
        sc: &Scenario,
        ctx: &BuildContext,
    ) -> Result<Box<dyn Controller>, ScenarioError> {
        let e = self.get(name).ok_or_else(|| {
            sc.field_err(
                "controllers",
                format!("no controller named `{name}`; registered: {}", self.list()),
            )
        })?;
        let table = sc.controller.get(name.name()).cloned().unwrap_or_default();
        (e.build)(ctx, &table).map_err(|b| sc.located_err(&field(name, &b.key), b.message))
    }

    /// Makes this the process's registry, the one [`Registry::current`]
    /// returns to every command. Once only, and before anything asked for
    /// the current registry (which fixes the shipped one).
    pub fn install(self) -> Result<(), RegistryError> {
        INSTALLED.set(self).map_err(|_| RegistryError::Installed)
    }

    /// The process's registry: the one installed, else the shipped one.
    pub fn current() -> &'static Registry {
        INSTALLED.get_or_init(Registry::shipped)
    }
}

/// The dotted field of `key` in `[controller.NAME]`.
fn field(name: &ControllerName, key: &str) -> String {
    if key.is_empty() {
        format!("controller.{name}")
    } else {
        format!("controller.{name}.{key}")
    }
}

/// The table as `P` ([`ControllerParams`]): serde's error with its key, a
/// key `P` does not read, a pair of the wrong length, or `P::check`.
fn read<P: ControllerParams>(table: &toml::Table) -> Result<P, BadParam> {
    // Read from text, as a scenario file is: from a `toml::Value`, serde
    // refuses a 3-entry pair with no word of the expected length, while
    // from text it takes the first two, which `unread` then names.
    let text = toml::to_string(table).map_err(|e| BadParam::new("", e.to_string()))?;
    let de = toml::Deserializer::parse(&text).map_err(|e| BadParam::new("", e.message()))?;
    let p: P = serde_path_to_error::deserialize(de).map_err(|e| {
        let key = e.path().to_string();
        BadParam::new(
            if key == "." { String::new() } else { key },
            e.into_inner().message().trim().to_string(),
        )
    })?;
    if let Some(bad) = unread(&toml::Value::Table(table.clone()), &to_value(&p), "") {
        return Err(bad);
    }
    p.check()?;
    Ok(p)
}

fn to_value<P: ControllerParams>(p: &P) -> toml::Value {
    toml::Value::try_from(p).unwrap_or(toml::Value::Table(toml::Table::new()))
}

fn to_table<P: ControllerParams>(p: &P) -> toml::Table {
    match to_value(p) {
        toml::Value::Table(t) => t,
        _ => toml::Table::new(),
    }
}

/// The first key of `given` that reading dropped (an unknown key, where
/// the type does not deny them), or an array whose length reading changed
/// (serde reads a `[hip, knee]` pair from the first two entries).
fn unread(given: &toml::Value, parsed: &toml::Value, path: &str) -> Option<BadParam> {
    let sub = |k: &str| {
        if path.is_empty() {
            k.to_string()
        } else {
            format!("{path}.{k}")
        }
    };
    match (given, parsed) {
        (toml::Value::Table(g), toml::Value::Table(p)) => {
            g.iter().find_map(|(k, v)| match p.get(k) {
                Some(pv) => unread(v, pv, &sub(k)),
                None => Some(BadParam::new(sub(k), "unknown key")),
            })
        }
        (toml::Value::Array(g), toml::Value::Array(p)) if g.len() != p.len() => {
            Some(BadParam::new(
                path,
                format!(
                    "has {} values, expected {}{}",
                    g.len(),
                    p.len(),
                    if p.len() == 2 { " ([hip, knee])" } else { "" }
                ),
            ))
        }
        (toml::Value::Array(g), toml::Value::Array(p)) => g
            .iter()
            .zip(p)
            .enumerate()
            .find_map(|(i, (a, b))| unread(a, b, &format!("{path}[{i}]"))),
        _ => None,
    }
}
