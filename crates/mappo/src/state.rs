//! The learner as bytes: one safetensors blob with every parameter (by its layout name), the
//! Adam moments (`adam.m.<name>`, `adam.v.<name>`), and the counters `adam.step`,
//! `iterations`, `updates` (i64, shape `[1]`), so a run's saved state can hold it as a named
//! blob beside MADDPG's and resume exactly. The header has one metadata key, `format` =
//! `chrono-mappo/1 n_agents=N obs_dim=D hidden=H`, checked on load so that another learner's
//! file (a MADDPG checkpoint) is refused with a message naming what it is.
//!
//! A learner with `mappo.obs-norm` also holds `obs-norm.count` (i64 `[1]`), `obs-norm.clip`,
//! `obs-norm.mean` and `obs-norm.m2` (f64, the clip `[1]`, the others one per joint-observation
//! feature); one with `mappo.value-norm` holds `value-norm.count`, `value-norm.mean` and
//! `value-norm.m2` (one per value head). A learner without them writes exactly the bytes it
//! wrote before they existed, and a blob's statistics must match the config it is loaded with:
//! a network fit to normalized inputs or targets is wrong without them, and a config that asks
//! for them cannot invent them.

use std::collections::HashMap;

use safetensors::tensor::{Dtype, SafeTensors, TensorView};

use crate::config::{MappoConfig, ValueNorm};
use crate::error::{Error, Result};
use crate::learner::{Mappo, NormStats};
use crate::normalize::RunningStats;
use chrono_nn::AdamState;

/// The `format` metadata's first word.
pub const FORMAT: &str = "chrono-mappo/1";

const COUNTERS: [&str; 3] = ["adam.step", "iterations", "updates"];

/// Tensor-name prefixes of the two normalizers' statistics.
const OBS_NORM: &str = "obs-norm";
const VALUE_NORM: &str = "value-norm";

type Owned = Vec<(String, Dtype, Vec<usize>, Vec<u8>)>;

fn push_stats(owned: &mut Owned, prefix: &str, st: &RunningStats) {
    let f64_bytes = |v: &[f64]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
    owned.push((format!("{prefix}.count"), Dtype::I64, vec![1], (st.count as i64).to_le_bytes().to_vec()));
    owned.push((format!("{prefix}.mean"), Dtype::F64, vec![st.dim()], f64_bytes(&st.mean)));
    owned.push((format!("{prefix}.m2"), Dtype::F64, vec![st.dim()], f64_bytes(&st.m2)));
}

fn i64_scalar(st: &SafeTensors<'_>, name: &str) -> Result<u64> {
    let t = st.tensor(name).map_err(|_| Error::State(format!("missing tensor `{name}`")))?;
    if t.dtype() != Dtype::I64 || t.shape() != [1] {
        return Err(Error::State(format!("tensor `{name}`: {:?} {:?}, expected I64 [1]", t.dtype(), t.shape())));
    }
    let b: [u8; 8] = t.data().try_into().map_err(|_| Error::State(format!("tensor `{name}`: not 8 bytes")))?;
    let v = i64::from_le_bytes(b);
    u64::try_from(v).map_err(|_| Error::State(format!("tensor `{name}` = {v}: must be >= 0")))
}

fn f64_vec(st: &SafeTensors<'_>, name: &str, len: usize) -> Result<Vec<f64>> {
    let t = st.tensor(name).map_err(|_| Error::State(format!("missing tensor `{name}`")))?;
    if t.dtype() != Dtype::F64 || t.shape() != [len] {
        return Err(Error::State(format!("tensor `{name}`: {:?} {:?}, expected F64 [{len}]", t.dtype(), t.shape())));
    }
    let v: Vec<f64> = t.data().chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().unwrap_or([0; 8]))).collect();
    if let Some(k) = v.iter().position(|x| !x.is_finite()) {
        return Err(Error::State(format!("tensor `{name}` holds a non-finite value at index {k}")));
    }
    Ok(v)
}

fn has_stats(st: &SafeTensors<'_>, prefix: &str) -> bool {
    st.names().iter().any(|n| n.strip_prefix(prefix).is_some_and(|r| r.starts_with('.')))
}

/// The statistics under `prefix` (`dim` features), checked: a count, finite means and
/// non-negative squared deviations.
fn read_stats(st: &SafeTensors<'_>, prefix: &str, dim: usize) -> Result<RunningStats> {
    let count = i64_scalar(st, &format!("{prefix}.count"))?;
    let mean = f64_vec(st, &format!("{prefix}.mean"), dim)?;
    let m2 = f64_vec(st, &format!("{prefix}.m2"), dim)?;
    if let Some(k) = m2.iter().position(|&x| x < 0.0) {
        return Err(Error::State(format!("tensor `{prefix}.m2` is negative at index {k}")));
    }
    Ok(RunningStats { count, mean, m2 })
}

/// Whether a blob's statistics and the config agree: `(key, has, wants)`.
fn check_stats(key: &str, has: bool, wants: bool) -> Result<()> {
    match (has, wants) {
        (false, true) => Err(Error::State(format!(
            "the learner has no {key} statistics (it was trained without mappo.{key}), and the config sets mappo.{key}"
        ))),
        (true, false) => Err(Error::State(format!(
            "the learner was trained with mappo.{key} (it holds its statistics), and the config leaves mappo.{key} off"
        ))),
        _ => Ok(()),
    }
}

/// The config a blob plays with: [`read_dims`]' `hidden`, and the normalizations whose
/// statistics it holds (with its saved observation clip), everything else default. For
/// playing a checkpoint's actor without its run's config.
pub fn playing_config(bytes: &[u8]) -> Result<MappoConfig> {
    let (_, _, hidden) = read_dims(bytes)?;
    let st = SafeTensors::deserialize(bytes).map_err(|e| Error::State(format!("not a safetensors blob ({e})")))?;
    let mut cfg = MappoConfig { hidden, ..Default::default() };
    if has_stats(&st, OBS_NORM) {
        cfg.obs_norm = true;
        cfg.obs_clip = f64_vec(&st, &format!("{OBS_NORM}.clip"), 1)?[0];
    }
    if has_stats(&st, VALUE_NORM) {
        cfg.value_norm = ValueNorm::Running;
    }
    Ok(cfg)
}

fn format_line(n: usize, d: usize, h: usize) -> String {
    format!("{FORMAT} n_agents={n} obs_dim={d} hidden={h}")
}

/// `(n_agents, obs_dim, hidden)` from a learner blob's `format` metadata, read without loading
/// the tensors, so that a caller can check them against its world before [`Mappo::from_bytes`].
pub fn read_dims(bytes: &[u8]) -> Result<(usize, usize, usize)> {
    let (_, meta) =
        SafeTensors::read_metadata(bytes).map_err(|e| Error::State(format!("not a safetensors blob ({e})")))?;
    let format = meta.metadata().as_ref().and_then(|m| m.get("format")).cloned().unwrap_or_default();
    let bad = || {
        Error::State(format!(
            "format {format:?}: not a MAPPO learner (expected \"{FORMAT} n_agents=N obs_dim=D hidden=H\")"
        ))
    };
    let mut it = format.split_whitespace();
    if it.next() != Some(FORMAT) {
        return Err(bad());
    }
    let mut dims = [0usize; 3];
    for (slot, key) in dims.iter_mut().zip(["n_agents", "obs_dim", "hidden"]) {
        let v = it.next().and_then(|kv| kv.strip_prefix(key)).and_then(|v| v.strip_prefix('='));
        *slot = v.and_then(|v| v.parse().ok()).filter(|&v| v > 0).ok_or_else(bad)?;
    }
    Ok((dims[0], dims[1], dims[2]))
}

impl Mappo {
    /// The learner as one safetensors blob (deterministic bytes: tensors in sorted name order,
    /// one metadata key).
    pub fn to_bytes(&self) -> Result<Vec<u8>> {
        let l = self.layout();
        let f32_bytes = |v: &[f32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
        let mut owned: Vec<(String, Dtype, Vec<usize>, Vec<u8>)> = Vec::new();
        for (prefix, flat) in [("", self.params()), ("adam.m.", &self.adam().m[..]), ("adam.v.", &self.adam().v[..])] {
            for s in &l.specs {
                owned.push((
                    format!("{prefix}{}", s.name),
                    Dtype::F32,
                    s.shape.clone(),
                    f32_bytes(&flat[s.offset..s.offset + s.len]),
                ));
            }
        }
        for (name, v) in COUNTERS.iter().zip([self.adam().step, self.iterations(), self.updates()]) {
            owned.push((name.to_string(), Dtype::I64, vec![1], (v as i64).to_le_bytes().to_vec()));
        }
        let stats = self.norm_stats();
        if let Some(st) = &stats.obs {
            push_stats(&mut owned, OBS_NORM, st);
            owned.push((
                format!("{OBS_NORM}.clip"),
                Dtype::F64,
                vec![1],
                self.config().obs_clip.to_le_bytes().to_vec(),
            ));
        }
        if let Some(st) = &stats.value {
            push_stats(&mut owned, VALUE_NORM, st);
        }
        owned.sort_by(|a, b| a.0.cmp(&b.0));
        let views = owned
            .iter()
            .map(|(n, dt, shape, data)| {
                Ok((n.as_str(), TensorView::new(*dt, shape.clone(), data).map_err(|e| Error::State(e.to_string()))?))
            })
            .collect::<Result<Vec<_>>>()?;
        let meta = HashMap::from([("format".to_string(), format_line(l.n_agents, l.obs_dim, l.hidden))]);
        safetensors::tensor::serialize(views, Some(meta)).map_err(|e| Error::State(e.to_string()))
    }

    /// A learner from [`Mappo::to_bytes`]'s blob, for `n_agents` agents with `obs_dim`
    /// observation floats and `cfg`'s sizes; every name, shape and value is checked.
    pub fn from_bytes(cfg: &MappoConfig, bytes: &[u8], n_agents: usize, obs_dim: usize) -> Result<Mappo> {
        cfg.validate()?;
        let st = SafeTensors::deserialize(bytes).map_err(|e| Error::State(format!("not a safetensors blob ({e})")))?;
        let format = SafeTensors::read_metadata(bytes)
            .ok()
            .and_then(|(_, m)| m.metadata().as_ref().and_then(|m| m.get("format").cloned()))
            .unwrap_or_default();
        let want = format_line(n_agents, obs_dim, cfg.hidden);
        if format != want {
            let what = if format.starts_with("chrono-maddpg") {
                "a MADDPG checkpoint, not a MAPPO learner"
            } else {
                "not this MAPPO learner"
            };
            return Err(Error::State(format!("format {format:?}: {what} (expected {want:?})")));
        }
        let l = crate::layout::layout(n_agents, obs_dim, cfg.hidden);
        let mut flats = Vec::new();
        for prefix in ["", "adam.m.", "adam.v."] {
            let mut flat = Vec::with_capacity(l.total_len);
            for s in &l.specs {
                let name = format!("{prefix}{}", s.name);
                let t = st.tensor(&name).map_err(|_| Error::State(format!("missing tensor `{name}`")))?;
                if t.dtype() != Dtype::F32 || t.shape() != s.shape.as_slice() {
                    return Err(Error::State(format!(
                        "tensor `{name}`: {:?} {:?}, expected F32 {:?}",
                        t.dtype(),
                        t.shape(),
                        s.shape
                    )));
                }
                let at = flat.len();
                flat.extend(t.data().chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])));
                if let Some(k) = flat[at..].iter().position(|x| !x.is_finite()) {
                    return Err(Error::State(format!("tensor `{name}` holds a non-finite value at flat index {k}")));
                }
            }
            flats.push(flat);
        }
        let mut counters = [0u64; 3];
        for (c, name) in counters.iter_mut().zip(COUNTERS) {
            *c = i64_scalar(&st, name)?;
        }
        let (has_obs, has_value) = (has_stats(&st, OBS_NORM), has_stats(&st, VALUE_NORM));
        check_stats("obs-norm", has_obs, cfg.obs_norm)?;
        check_stats("value-norm", has_value, cfg.value_norm != ValueNorm::Off)?;
        let stats = NormStats {
            obs: has_obs.then(|| read_stats(&st, OBS_NORM, n_agents * obs_dim)).transpose()?,
            value: has_value.then(|| read_stats(&st, VALUE_NORM, n_agents)).transpose()?,
        };
        let v = flats.pop().unwrap_or_default();
        let m = flats.pop().unwrap_or_default();
        let params = flats.pop().unwrap_or_default();
        let adam = AdamState { m, v, step: counters[0] };
        Mappo::from_parts(cfg.clone(), n_agents, obs_dim, params, Some(adam), counters[1], counters[2], stats)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn round_trip_is_exact_and_bad_blobs_are_named() {
        let cfg = MappoConfig { hidden: 8, ..Default::default() };
        let mut a = cfg.init(3, 17, &mut ChaCha8Rng::seed_from_u64(3)).unwrap();
        a.params_mut()[5] = 0.25;
        let bytes = a.to_bytes().unwrap();
        assert_eq!(bytes, a.to_bytes().unwrap(), "deterministic bytes");
        let b = Mappo::from_bytes(&cfg, &bytes, 3, 17).unwrap();
        assert_eq!(b.params(), a.params());
        assert_eq!(b.adam(), a.adam());
        assert_eq!((b.iterations(), b.updates()), (a.iterations(), a.updates()));
        let e = Mappo::from_bytes(&cfg, &bytes, 4, 22).unwrap_err().to_string();
        assert!(e.contains("not this MAPPO learner"), "{e}");
        assert_eq!(read_dims(&bytes).unwrap(), (3, 17, 8));
        let e = Mappo::from_bytes(&cfg, &bytes[..bytes.len() / 2], 3, 17).unwrap_err().to_string();
        assert!(e.starts_with("mappo state: not a safetensors blob"), "{e}");
        // A MADDPG checkpoint (its header as chrono-maddpg writes it; chrono-run's tests hand a
        // real one to this loader) is named as such.
        let data = 0f32.to_le_bytes();
        let view = TensorView::new(Dtype::F32, vec![1], &data).unwrap();
        let header = "chrono-maddpg/1 n_agents=3 obs_dim=17 hidden=8".to_string();
        let meta = HashMap::from([("format".to_string(), header)]);
        let mbytes = safetensors::tensor::serialize([("actor.fc1.bias", view)], Some(meta)).unwrap();
        let e = Mappo::from_bytes(&cfg, &mbytes, 3, 17).unwrap_err().to_string();
        assert!(e.contains("a MADDPG checkpoint, not a MAPPO learner"), "{e}");
        let e = read_dims(&mbytes).unwrap_err().to_string();
        assert!(e.contains("chrono-maddpg/1") && e.contains("not a MAPPO learner"), "{e}");
    }
}
