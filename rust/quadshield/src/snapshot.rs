//! Snapshots of a batch: everything a batch's future depends on, as plain data ([`Snapshot`])
//! and as bytes ([`Snapshot::encode`], [`Snapshot::decode`]). A batch restored from a snapshot
//! ([`Batch::from_snapshot`]) continues bit for bit as the batch it was taken of would have.
//!
//! What is saved: the settings (the environment's and the shield's, through their declared schema:
//! every key, so a new setting is saved with no change here), the autoreset mode, the number of
//! threads (results never depend on it), and every vehicle in full: its true and observed states,
//! its true and nominal parameters, its random streams (starts and obstacles, the plant's), its
//! plant (wind, gusts, thrust gains, motors, the inputs in flight), its obstacles, its episode
//! steps, whether a reset is pending, the shield's memory of it and the last applied action and
//! shield correction. Nothing else in a batch carries state from one step to the next (the
//! shield's QP buffers are scratch, refilled at every solve).
//!
//! # The byte format and its version policy
//!
//! ```text
//!     magic "QSSNAP\0\0" | format version u32 | layout fingerprint u64 | writer's crate version
//!     (u64 length + UTF-8) | payload length u64 | payload checksum u64 (FNV-1a) | payload
//! ```
//!
//! All integers little endian, every `f64` as its 64 bits (NaN payloads included). The payload
//! is the [`Snapshot`] field by field in the order of the `record!` lists below. A blob is read
//! only by a build with the same [`FORMAT_VERSION`] and the same layout fingerprint: the
//! fingerprint is computed from those lists (each record's fields and their types, recursively),
//! so adding, removing, reordering or retyping a field of any record refuses the blobs of other
//! builds with a clear error, without anyone remembering to bump a number. [`FORMAT_VERSION`] is
//! bumped by hand only when the rules of the encoding itself change (the header, how a type is
//! written) or a field keeps its type but changes its meaning. There is no migration: a
//! snapshot resumes a run with the build that wrote it. A wrong magic, a truncated or corrupted
//! blob (checksum), trailing bytes, a bad tag or a settings value the settings refuse are
//! errors ([`Error::InvalidArgument`] naming `snapshot`), never a panic.
//!
//! # Adding per-vehicle state
//!
//! A new field of [`Vehicle`], [`Plant`], [`ShieldMemory`] or another record is one line: its name
//! in that record's `record!` list below (the decoder builds each record with a struct literal,
//! so a field left out of its list does not compile). A new type of field needs [`Field`] (a
//! record of its own is one `record!` line; an enum, a code per variant).

use crate::batch::{Batch, Vehicle, MAX_ENVS};
use crate::disturbance::Plant;
use crate::error::{Error, Result};
use crate::params::QuadParams;
use crate::rng::Rng;
use crate::scenario::{Leg, Sphere, MAX_OBSTACLES};
use crate::schema::{Settings, Value};
use crate::settings::{Autoreset, EnvSettings};
use crate::shield::{Estimates, Manoeuvre, Plan, Script, ShieldMemory, ShieldSettings};

/// The version of the encoding rules (see the [module documentation](self) for when it changes).
pub const FORMAT_VERSION: u32 = 1;

/// The first bytes of every snapshot.
const MAGIC: &[u8; 8] = b"QSSNAP\0\0";

/// Deepest nesting of a settings value (a corrupted blob must not overflow the stack).
const MAX_VALUE_DEPTH: usize = 32;

/// A batch as plain data: everything its future depends on. [`Batch::snapshot`] takes one,
/// [`Batch::from_snapshot`] builds a batch from one; the fields may be read and changed in
/// between (the batch checks them as it would its arguments).
#[derive(Debug, Clone)]
pub struct Snapshot {
    /// The environment's settings.
    pub settings: EnvSettings,
    /// What the batch does with ended episodes.
    pub autoreset: Autoreset,
    /// The shield's settings, if there is a shield.
    pub shield: Option<ShieldSettings>,
    /// The worker threads (`None`: rayon's global pool). Results never depend on it.
    pub num_threads: Option<usize>,
    /// The vehicles, in full.
    pub vehicles: Vec<Vehicle>,
}

/// The refusal of a snapshot: "invalid value for `snapshot`: <reason>".
fn refused(reason: impl Into<String>) -> Error {
    Error::invalid("snapshot", reason)
}

/// What the decoder reads from: the payload, with a position.
pub struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn new(bytes: &'a [u8]) -> Self {
        Reader { bytes, at: 0 }
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8]> {
        if self.bytes.len() - self.at < n {
            return Err(refused(format!(
                "truncated: {n} bytes needed at offset {} of {}",
                self.at,
                self.bytes.len()
            )));
        }
        let out = &self.bytes[self.at..self.at + n];
        self.at += n;
        Ok(out)
    }

    fn array<const N: usize>(&mut self) -> Result<[u8; N]> {
        let mut a = [0; N];
        a.copy_from_slice(self.take(N)?);
        Ok(a)
    }

    fn u64(&mut self) -> Result<u64> {
        Ok(u64::from_le_bytes(self.array()?))
    }

    fn u8(&mut self) -> Result<u8> {
        Ok(self.array::<1>()?[0])
    }

    /// A length of items of at least one byte each: never beyond what is left (a corrupted
    /// length must not allocate gigabytes).
    fn len(&mut self, what: &str) -> Result<usize> {
        let n = self.u64()?;
        let left = (self.bytes.len() - self.at) as u64;
        if n > left {
            return Err(refused(format!(
                "corrupted: {what} of {n} entries, {left} bytes left"
            )));
        }
        Ok(n as usize)
    }

    fn tag(&mut self, what: &str, count: u8) -> Result<u8> {
        let t = self.u8()?;
        if t >= count {
            return Err(refused(format!("corrupted: {what} tag {t}")));
        }
        Ok(t)
    }

    fn string(&mut self) -> Result<String> {
        let n = self.len("a string")?;
        String::from_utf8(self.take(n)?.to_vec())
            .map_err(|_| refused("corrupted: a string is not UTF-8"))
    }
}

fn put_u64(w: &mut Vec<u8>, v: u64) {
    w.extend_from_slice(&v.to_le_bytes());
}

fn put_str(w: &mut Vec<u8>, s: &str) {
    put_u64(w, s.len() as u64);
    w.extend_from_slice(s.as_bytes());
}

/// A type a snapshot holds: written, read back exactly, and described for the fingerprint.
pub trait Field: Sized {
    /// Appends the value.
    fn put(&self, w: &mut Vec<u8>);
    /// Reads a value written by [`Field::put`].
    fn take(r: &mut Reader<'_>) -> Result<Self>;
    /// Appends the type's layout (what the fingerprint is computed from).
    fn layout(out: &mut String);
}

impl Field for f64 {
    fn put(&self, w: &mut Vec<u8>) {
        put_u64(w, self.to_bits());
    }
    fn take(r: &mut Reader<'_>) -> Result<Self> {
        Ok(f64::from_bits(r.u64()?))
    }
    fn layout(out: &mut String) {
        out.push_str("f64");
    }
}

impl Field for u64 {
    fn put(&self, w: &mut Vec<u8>) {
        put_u64(w, *self);
    }
    fn take(r: &mut Reader<'_>) -> Result<Self> {
        r.u64()
    }
    fn layout(out: &mut String) {
        out.push_str("u64");
    }
}

impl Field for u32 {
    fn put(&self, w: &mut Vec<u8>) {
        put_u64(w, u64::from(*self));
    }
    fn take(r: &mut Reader<'_>) -> Result<Self> {
        let v = r.u64()?;
        u32::try_from(v).map_err(|_| refused(format!("a step count of {v} is out of range")))
    }
    fn layout(out: &mut String) {
        out.push_str("u32");
    }
}

impl Field for usize {
    fn put(&self, w: &mut Vec<u8>) {
        put_u64(w, *self as u64);
    }
    fn take(r: &mut Reader<'_>) -> Result<Self> {
        let v = r.u64()?;
        usize::try_from(v).map_err(|_| refused(format!("a count of {v} does not fit this machine")))
    }
    fn layout(out: &mut String) {
        out.push_str("u64");
    }
}

impl Field for bool {
    fn put(&self, w: &mut Vec<u8>) {
        w.push(*self as u8);
    }
    fn take(r: &mut Reader<'_>) -> Result<Self> {
        Ok(r.tag("a bool", 2)? == 1)
    }
    fn layout(out: &mut String) {
        out.push_str("bool");
    }
}

impl<T: Field + Copy + Default, const N: usize> Field for [T; N] {
    fn put(&self, w: &mut Vec<u8>) {
        for x in self {
            x.put(w);
        }
    }
    fn take(r: &mut Reader<'_>) -> Result<Self> {
        let mut a = [T::default(); N];
        for x in &mut a {
            *x = T::take(r)?;
        }
        Ok(a)
    }
    fn layout(out: &mut String) {
        out.push('[');
        T::layout(out);
        out.push_str(&format!(";{N}]"));
    }
}

impl<T: Field> Field for Option<T> {
    fn put(&self, w: &mut Vec<u8>) {
        match self {
            None => w.push(0),
            Some(x) => {
                w.push(1);
                x.put(w);
            }
        }
    }
    fn take(r: &mut Reader<'_>) -> Result<Self> {
        Ok(match r.tag("an option", 2)? {
            0 => None,
            _ => Some(T::take(r)?),
        })
    }
    fn layout(out: &mut String) {
        out.push_str("Option<");
        T::layout(out);
        out.push('>');
    }
}

impl<T: Field> Field for Vec<T> {
    fn put(&self, w: &mut Vec<u8>) {
        put_u64(w, self.len() as u64);
        for x in self {
            x.put(w);
        }
    }
    fn take(r: &mut Reader<'_>) -> Result<Self> {
        let n = r.len("a list")?;
        (0..n).map(|_| T::take(r)).collect()
    }
    fn layout(out: &mut String) {
        out.push_str("Vec<");
        T::layout(out);
        out.push('>');
    }
}

fn put_value(w: &mut Vec<u8>, v: &Value) {
    match v {
        Value::Null => w.push(0),
        Value::Bool(b) => {
            w.push(1);
            w.push(*b as u8);
        }
        Value::Int(i) => {
            w.push(2);
            w.extend_from_slice(&i.to_le_bytes());
        }
        Value::Float(f) => {
            w.push(3);
            f.put(w);
        }
        Value::Str(s) => {
            w.push(4);
            put_str(w, s);
        }
        Value::List(items) => {
            w.push(5);
            put_u64(w, items.len() as u64);
            for x in items {
                put_value(w, x);
            }
        }
        Value::Map(items) => {
            w.push(6);
            put_u64(w, items.len() as u64);
            for (k, x) in items {
                put_str(w, k);
                put_value(w, x);
            }
        }
        Value::Other(name) => {
            w.push(7);
            put_str(w, name);
        }
    }
}

fn take_value(r: &mut Reader<'_>, depth: usize) -> Result<Value> {
    if depth > MAX_VALUE_DEPTH {
        return Err(refused("corrupted: settings nested too deep"));
    }
    Ok(match r.tag("a settings value", 8)? {
        0 => Value::Null,
        1 => Value::Bool(bool::take(r)?),
        2 => Value::Int(i64::from_le_bytes(r.array()?)),
        3 => Value::Float(f64::take(r)?),
        4 => Value::Str(r.string()?),
        5 => {
            let n = r.len("a settings list")?;
            Value::List(
                (0..n)
                    .map(|_| take_value(r, depth + 1))
                    .collect::<Result<_>>()?,
            )
        }
        6 => {
            let n = r.len("a settings dict")?;
            let mut items = Vec::with_capacity(n);
            for _ in 0..n {
                let k = r.string()?;
                items.push((k, take_value(r, depth + 1)?));
            }
            Value::Map(items)
        }
        _ => Value::Other(r.string()?),
    })
}

/// Settings structs are saved through their declared schema (every key and its value) and read
/// back through it (validated), so that a new setting needs nothing here.
macro_rules! via_schema {
    ($($ty:ty),* $(,)?) => {$(
        impl Field for $ty {
            fn put(&self, w: &mut Vec<u8>) {
                put_value(w, &self.to_map());
            }
            fn take(r: &mut Reader<'_>) -> Result<Self> {
                let v = take_value(r, 0)?;
                <$ty>::from_value_on(<$ty>::default(), "", &v).map_err(|e| {
                    refused(format!("its {} settings are refused: {e}", <$ty as Settings>::NAME))
                })
            }
            fn layout(out: &mut String) {
                out.push_str(concat!("schema:", stringify!($ty)));
            }
        }
    )*};
}

via_schema!(EnvSettings, ShieldSettings, QuadParams);

/// The one-line field list of a record: `record!(Name { field, field, ... });` writes and reads
/// the fields in this order and describes them for the fingerprint.
macro_rules! record {
    ($name:ident { $($field:ident),* $(,)? } $(derived { $($derived:ident),* $(,)? })?) => {
        impl Field for $name {
            fn put(&self, w: &mut Vec<u8>) {
                $( Field::put(&self.$field, w); )*
            }
            fn take(r: &mut Reader<'_>) -> Result<Self> {
                Ok($name {
                    $( $field: Field::take(r)?, )*
                    $( $( $derived: Default::default(), )* )?
                })
            }
            fn layout(out: &mut String) {
                out.push_str(concat!(stringify!($name), "{"));
                $(
                    out.push_str(concat!(stringify!($field), ":"));
                    layout_of(out, |s: &$name| &s.$field);
                    out.push(';');
                )*
                out.push('}');
            }
        }
    };
}

/// The layout of the type a field accessor returns (the record macro's way to name a field's
/// type without writing it).
fn layout_of<S, T: Field>(out: &mut String, _field: impl Fn(&S) -> &T) {
    T::layout(out);
}

// The records. A new field of one of these structs goes into its list (see the module docs).
record!(Snapshot {
    settings,
    autoreset,
    shield,
    num_threads,
    vehicles,
});
record!(Vehicle {
    state,
    observed,
    params,
    base_params,
    plant,
    on_ground,
    obstacles,
    steps,
    shield_memory,
    previous_action,
    shield_correction,
    error_integral,
    drawn_leg,
    rng,
    needs_reset,
} derived {
    // Set from the settings (and `drawn_leg`) when the batch is assembled.
    reference,
});
record!(Plant {
    wind_mean,
    gust,
    thrust_gain,
    motors,
    queue,
    rng,
});
record!(ShieldMemory {
    saved_by,
    predicted,
    motors,
    estimates,
    rest_ball,
    script,
    searched,
});
record!(Script {
    knots,
    knot_steps,
    steps,
    flown,
    then,
});
record!(Estimates {
    accel,
    angular,
    angular_steps,
    mass,
    mass_steps,
    inertia_ratio,
    inertia_steps,
    thrust_accel,
    torque_accel,
});
record!(Plan {
    manoeuvre,
    settling,
});
record!(Sphere { center, radius });
record!(Leg { from, to, duration });
record!(Rng { s });

impl Field for Manoeuvre {
    fn put(&self, w: &mut Vec<u8>) {
        w.push(self.code());
    }
    fn take(r: &mut Reader<'_>) -> Result<Self> {
        let t = r.u8()?;
        Manoeuvre::ALL
            .into_iter()
            .find(|m| m.code() == t)
            .ok_or_else(|| refused(format!("corrupted: manoeuvre code {t}")))
    }
    fn layout(out: &mut String) {
        out.push_str("Manoeuvre");
        for m in Manoeuvre::ALL {
            out.push_str(&format!(":{}={}", m.name(), m.code()));
        }
    }
}

impl Field for Autoreset {
    fn put(&self, w: &mut Vec<u8>) {
        w.push(match self {
            Autoreset::NextStep => 0,
            Autoreset::SameStep => 1,
            Autoreset::Disabled => 2,
        });
    }
    fn take(r: &mut Reader<'_>) -> Result<Self> {
        Ok(match r.tag("an autoreset mode", 3)? {
            0 => Autoreset::NextStep,
            1 => Autoreset::SameStep,
            _ => Autoreset::Disabled,
        })
    }
    fn layout(out: &mut String) {
        out.push_str("Autoreset:next_step=0:same_step=1:disabled=2");
    }
}

/// FNV-1a, 64 bits: the payload's checksum and the layout's fingerprint (stable everywhere).
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xCBF2_9CE4_8422_2325, |h, b| {
        (h ^ u64::from(*b)).wrapping_mul(0x0000_0100_0000_01B3)
    })
}

impl Snapshot {
    /// The layout every record of a snapshot has in this build (what the fingerprint hashes).
    pub fn layout() -> String {
        let mut s = String::new();
        <Snapshot as Field>::layout(&mut s);
        s
    }

    /// The fingerprint of [`Snapshot::layout`].
    pub fn fingerprint() -> u64 {
        fnv1a(Snapshot::layout().as_bytes())
    }

    /// The snapshot as bytes (see the [module documentation](self) for the format).
    pub fn encode(&self) -> Vec<u8> {
        let mut payload = Vec::new();
        self.put(&mut payload);
        let mut out = Vec::with_capacity(payload.len() + 64);
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        put_u64(&mut out, Snapshot::fingerprint());
        put_str(&mut out, env!("CARGO_PKG_VERSION"));
        put_u64(&mut out, payload.len() as u64);
        put_u64(&mut out, fnv1a(&payload));
        out.extend_from_slice(&payload);
        out
    }

    /// Reads bytes written by [`Snapshot::encode`] of a build of the same format version and
    /// layout; anything else is refused with what is wrong.
    pub fn decode(bytes: &[u8]) -> Result<Snapshot> {
        let mut r = Reader::new(bytes);
        let not_one = || refused("not a quadshield snapshot (no QSSNAP header)");
        if r.take(MAGIC.len()).map_err(|_| not_one())? != MAGIC {
            return Err(not_one());
        }
        let version = u32::from_le_bytes(r.array()?);
        let fingerprint = r.u64()?;
        let writer = r.string()?;
        if version != FORMAT_VERSION {
            return Err(refused(format!(
                "written in snapshot format version {version} (quadshield {writer}); this \
                 build (quadshield {}) reads version {FORMAT_VERSION} only: restore it with \
                 the version that wrote it",
                env!("CARGO_PKG_VERSION")
            )));
        }
        if fingerprint != Snapshot::fingerprint() {
            return Err(refused(format!(
                "written by a build (quadshield {writer}) whose saved state has another layout \
                 (fingerprint {fingerprint:#018x}, this build's {:#018x}): restore it with the \
                 build that wrote it",
                Snapshot::fingerprint()
            )));
        }
        let len = r.u64()?;
        let checksum = r.u64()?;
        let payload = &bytes[r.at..];
        if payload.len() as u64 != len {
            return Err(refused(format!(
                "truncated or padded: a payload of {len} bytes announced, {} present",
                payload.len()
            )));
        }
        if fnv1a(payload) != checksum {
            return Err(refused("corrupted: the payload's checksum does not match"));
        }
        let mut p = Reader::new(payload);
        let snap = Snapshot::take(&mut p)?;
        if p.at != payload.len() {
            return Err(refused(format!(
                "corrupted: {} bytes left after the snapshot",
                payload.len() - p.at
            )));
        }
        Ok(snap)
    }

    /// Checks what the settings' own validation does not: the vehicles against the settings.
    pub(crate) fn check(&self) -> Result<()> {
        let n = self.vehicles.len();
        if n == 0 || n > MAX_ENVS {
            return Err(refused(format!(
                "holds {n} vehicles; a batch holds 1..={}",
                MAX_ENVS
            )));
        }
        for (i, v) in self.vehicles.iter().enumerate() {
            if v.obstacles.len() > MAX_OBSTACLES {
                return Err(refused(format!(
                    "vehicle {i} has {} obstacles, at most {MAX_OBSTACLES}",
                    v.obstacles.len()
                )));
            }
            v.base_params
                .validate()
                .and_then(|_| v.params.validate())
                .map_err(|e| refused(format!("vehicle {i}'s parameters are refused: {e}")))?;
        }
        Ok(())
    }
}

impl Batch {
    /// The batch as plain data (a copy): [`Batch::from_snapshot`] continues it bit for bit.
    pub fn snapshot(&self) -> Snapshot {
        Snapshot {
            settings: self.settings().clone(),
            autoreset: self.autoreset(),
            shield: self.shield().copied(),
            num_threads: self.num_threads(),
            vehicles: self.vehicles().to_vec(),
        }
    }

    /// The batch of a snapshot, checked as [`Batch::new`], [`Batch::set_shield`] and
    /// [`Batch::set_params`] check their arguments.
    pub fn from_snapshot(snapshot: Snapshot) -> Result<Batch> {
        snapshot.check()?;
        let s = snapshot;
        Batch::assemble(s.settings, s.autoreset, s.shield, s.num_threads, s.vehicles)
    }

    /// [`Batch::snapshot`] as bytes ([`Snapshot::encode`]).
    pub fn to_bytes(&self) -> Vec<u8> {
        self.snapshot().encode()
    }

    /// The batch of bytes written by [`Batch::to_bytes`] ([`Snapshot::decode`]).
    pub fn from_bytes(bytes: &[u8]) -> Result<Batch> {
        Batch::from_snapshot(Snapshot::decode(bytes)?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::batch::StepReport;
    use crate::disturbance::DisturbanceSettings;
    use crate::model::INPUT_DIM;

    fn realistic(scenario: &str) -> EnvSettings {
        let mut s = EnvSettings::preset(scenario).unwrap();
        s.disturbance = DisturbanceSettings {
            delay: 2,
            ..DisturbanceSettings::realistic()
        };
        s.max_steps = 30;
        s.start_noise = 0.1;
        s.obs_previous_action = true;
        s.obs_shield_correction = true;
        s.obs_error_integral = 2.0;
        s
    }

    /// Steps `b` `steps` times with deterministic actions; returns every output, bit for bit.
    fn run(b: &mut Batch, from: usize, steps: usize) -> Vec<u64> {
        let (n, d) = (b.len(), b.obs_dim());
        let (mut obs, mut fin) = (vec![0.0f32; n * d], vec![0.0f32; n * d]);
        let mut reports = vec![StepReport::default(); n];
        let mut out = Vec::new();
        for k in from..from + steps {
            let actions: Vec<f32> = (0..n * INPUT_DIM)
                .map(|j| (((k * 31 + j * 7) % 17) as f32 / 8.0 - 1.0) * 0.6)
                .collect();
            b.step(&actions, &mut obs, &mut reports, &mut fin).unwrap();
            out.extend(obs.iter().map(|x| x.to_bits() as u64));
            for r in &reports {
                out.extend([r.reward.to_bits(), r.terminated as u64, r.truncated as u64]);
                out.extend([r.has_final as u64, r.was_reset as u64, r.cost.to_bits()]);
                out.extend(r.applied_input.iter().map(|x| x.to_bits()));
                out.push(r.shield.correction.to_bits());
                out.push(r.barrier_true.to_bits());
                if r.has_final {
                    out.extend(fin.iter().map(|x| x.to_bits() as u64));
                }
            }
        }
        out
    }

    fn batch(scenario: &str, autoreset: Autoreset, shield: bool, threads: Option<usize>) -> Batch {
        let mut b = Batch::new(realistic(scenario), 5, autoreset, threads).unwrap();
        if shield {
            b.set_shield(Some(ShieldSettings::default())).unwrap();
        }
        let d = b.obs_dim();
        b.reset(Some(&[3, 4, 5, 6, 7]), None, None, &mut vec![0.0; 5 * d])
            .unwrap();
        b
    }

    /// A batch restored from its bytes continues bit for bit, through episode ends.
    #[test]
    fn restored_batch_continues_bit_for_bit() {
        for (scenario, autoreset, shield) in [
            ("paper", Autoreset::NextStep, true),
            ("obstacle_field", Autoreset::SameStep, true),
            ("obstacle_field", Autoreset::NextStep, false),
        ] {
            let mut a = batch(scenario, autoreset, shield, None);
            run(&mut a, 0, 17);
            let bytes = a.to_bytes();
            let mut b = Batch::from_bytes(&bytes).unwrap();
            assert_eq!(b.to_bytes(), bytes, "{scenario}: the copy's bytes");
            let (ra, rb) = (run(&mut a, 17, 50), run(&mut b, 17, 50));
            assert!(ra == rb, "{scenario} {autoreset:?} shield={shield}");
        }
    }

    /// The threads do not change the results (a snapshot of a one-thread batch, restored with
    /// several).
    #[test]
    fn threads_do_not_matter() {
        let mut a = Batch::new(
            realistic("obstacle_field"),
            300,
            Autoreset::SameStep,
            Some(1),
        )
        .unwrap();
        let d = a.obs_dim();
        a.reset(None, None, None, &mut vec![0.0; 300 * d]).unwrap();
        run(&mut a, 0, 5);
        let mut snap = a.snapshot();
        snap.num_threads = Some(2);
        let mut b = Batch::from_snapshot(snap).unwrap();
        assert_eq!(b.num_threads(), Some(2));
        assert!(run(&mut a, 5, 40) == run(&mut b, 5, 40));
    }

    #[test]
    fn settings_round_trip_through_the_schema() {
        for s in [
            EnvSettings::default(),
            EnvSettings::obstacle_field(),
            realistic("paper"),
            EnvSettings {
                max_tracking_error: Some(3.0),
                obstacles: crate::scenario::Obstacles::Fixed(Vec::new()),
                ..realistic("obstacle_field")
            },
        ] {
            let mut w = Vec::new();
            s.put(&mut w);
            assert_eq!(EnvSettings::take(&mut Reader::new(&w)).unwrap(), s);
        }
        let sh = ShieldSettings::paper();
        let mut w = Vec::new();
        sh.put(&mut w);
        assert_eq!(ShieldSettings::take(&mut Reader::new(&w)).unwrap(), sh);
    }

    /// Every damaged blob is refused with what is wrong, never a panic.
    #[test]
    fn damaged_blobs_are_refused() {
        let bytes = batch("paper", Autoreset::NextStep, true, None).to_bytes();
        let reason = |b: &[u8]| match Batch::from_bytes(b) {
            Err(Error::InvalidArgument { name, reason }) if name == "snapshot" => reason,
            Err(e) => panic!("{e}"),
            Ok(_) => panic!("accepted"),
        };
        assert!(reason(b"pickle").contains("not a quadshield snapshot"));
        let mut v = bytes.clone();
        v[8] = 99;
        assert!(reason(&v).contains("format version 99"), "{}", reason(&v));
        let mut v = bytes.clone();
        v[12] ^= 1;
        assert!(reason(&v).contains("layout"));
        let mut v = bytes.clone();
        let last = v.len() - 9;
        v[last] ^= 0x10;
        assert!(reason(&v).contains("checksum"));
        assert!(reason(&bytes[..bytes.len() - 3]).contains("truncated"));
        for cut in (0..bytes.len()).step_by(97) {
            assert!(Batch::from_bytes(&bytes[..cut]).is_err());
        }
    }

    #[test]
    fn the_layout_names_every_record() {
        let l = Snapshot::layout();
        for part in [
            "Vehicle{",
            "Plant{",
            "ShieldMemory{",
            "queue:[[f64;4];20]",
            "Rng{s:[u64;4]",
        ] {
            assert!(l.contains(part), "{part} in {l}");
        }
    }
}
