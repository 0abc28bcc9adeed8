//! Self-describing checkpoints in safetensors.
//!
//! Tensors carry the authors' names (`W`, `b`, `Uz`, ..., `W_1`, `b_1`, see
//! [`crate::net::Architecture::tensors`]), so the authors' networks load as they are. Our files
//! add metadata: `auv_dgm.format`, `auv_dgm.config` (the whole [`Config`] as TOML: architecture,
//! disturbance, problem, sampling, training, seed), `auv_dgm.step`, `auv_dgm.seconds`; a
//! training checkpoint also holds Adam's moments as tensors `adam.m` and `adam.v`. Writes are
//! atomic. The file gives what it holds; [`crate::control::loaded`] makes a controller of it.

use crate::config::Config;
use crate::fsutil::write_atomic;
use crate::net::{Architecture, DgmNet, INPUTS, Output, Real};
use crate::{Error, Result};
use safetensors::{Dtype, SafeTensors, tensor::TensorView};
use std::collections::HashMap;
use std::path::Path;

/// The largest file [`load`] reads, 3 GiB: the largest network ([`crate::net::MAX_WIDTH`],
/// [`crate::net::MAX_LAYERS`]: 68 million parameters) with Adam's three vectors, in f64, is
/// 2.2 GB.
pub const MAX_FILE_BYTES: u64 = 3 << 30;

/// Adam's state: the moments and the moving average of the iterates (what a checkpoint stores
/// to resume a run exactly).
#[derive(Debug, Clone, PartialEq)]
pub struct AdamState<T> {
    /// First moments.
    pub m: Vec<T>,
    /// Second moments.
    pub v: Vec<T>,
    /// Moving average of the iterates (`training.average_decay`); empty when not used.
    pub average: Vec<T>,
}

/// Value of `auv_dgm.format` in files we write.
pub const FORMAT: &str = "auv-dgm/1";

/// What a file says about the network besides its weights.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelInfo {
    /// The run's configuration; `None` for foreign files such as the authors' networks.
    pub config: Option<Config>,
    /// Adam steps done when written.
    pub step: u64,
    /// Training seconds spent up to `step`.
    pub seconds: f64,
    /// All metadata of the file, as stored.
    pub metadata: HashMap<String, String>,
}

/// A loaded file: the network (in f64; exact for f32 files), its info and, for training
/// checkpoints, Adam's state.
#[derive(Debug, Clone)]
pub struct Loaded {
    /// The network.
    pub net: DgmNet<f64>,
    /// Metadata.
    pub info: ModelInfo,
    /// Adam's moments, when the file is a training checkpoint.
    pub adam: Option<AdamState<f64>>,
}

fn to_bytes<T: Real>(v: &[T]) -> Vec<u8> {
    let mut out = Vec::with_capacity(v.len() * 8);
    for x in v {
        match T::DTYPE {
            Dtype::F32 => out.extend_from_slice(&(x.as_f64() as f32).to_le_bytes()),
            _ => out.extend_from_slice(&x.as_f64().to_le_bytes()),
        }
    }
    out
}

/// Writes the network (and, with `adam`, Adam's state) with its configuration to `path`,
/// atomically.
pub fn save<T: Real>(
    path: &Path,
    net: &DgmNet<T>,
    config: &Config,
    step: u64,
    seconds: f64,
    adam: Option<&AdamState<T>>,
) -> Result<()> {
    let specs = net.arch.tensors();
    let mut buffers: Vec<(String, Vec<usize>, Vec<u8>)> = specs
        .iter()
        .map(|t| {
            let n = t.shape[0] * t.shape[1];
            (
                t.name.clone(),
                t.shape.to_vec(),
                to_bytes(&net.params[t.offset..t.offset + n]),
            )
        })
        .collect();
    if let Some(a) = adam {
        buffers.push(("adam.m".into(), vec![a.m.len()], to_bytes(&a.m)));
        buffers.push(("adam.v".into(), vec![a.v.len()], to_bytes(&a.v)));
        if !a.average.is_empty() {
            buffers.push((
                "adam.average".into(),
                vec![a.average.len()],
                to_bytes(&a.average),
            ));
        }
    }
    let views: Vec<(String, TensorView<'_>)> = buffers
        .iter()
        .map(|(n, s, b)| {
            (
                n.clone(),
                TensorView::new(T::DTYPE, s.clone(), b).expect("sizes match"),
            )
        })
        .collect();
    let mut meta = HashMap::new();
    meta.insert("auv_dgm.format".to_string(), FORMAT.to_string());
    meta.insert("auv_dgm.config".to_string(), config.to_toml());
    meta.insert("auv_dgm.step".to_string(), step.to_string());
    meta.insert("auv_dgm.seconds".to_string(), format!("{seconds:.3}"));
    meta.insert("auv_dgm.precision".to_string(), T::NAME.to_string());
    meta.insert("input_order".to_string(), "t,x,y,vx,vy".to_string());
    let bytes = safetensors::serialize(views, Some(meta))
        .map_err(|e| Error::checkpoint(path, format!("cannot serialise: {e}")))?;
    write_atomic(path, &bytes)
}

fn read_floats(path: &Path, name: &str, view: &TensorView<'_>, want: &[usize]) -> Result<Vec<f64>> {
    if view.shape() != want {
        return Err(Error::checkpoint(
            path,
            format!(
                "tensor `{name}` has shape {:?}, expected {want:?} for this architecture",
                view.shape()
            ),
        ));
    }
    let data = view.data();
    let vals: Vec<f64> = match view.dtype() {
        Dtype::F32 => data
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().unwrap()) as f64)
            .collect(),
        Dtype::F64 => data
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
            .collect(),
        other => {
            return Err(Error::checkpoint(
                path,
                format!("tensor `{name}` has dtype {other:?}; only F32 and F64 are supported"),
            ));
        }
    };
    if let Some(i) = vals.iter().position(|v| !v.is_finite()) {
        return Err(Error::checkpoint(
            path,
            format!(
                "tensor `{name}` holds a non-finite value ({}) at flat index {i}",
                vals[i]
            ),
        ));
    }
    Ok(vals)
}

/// Reads a network file: ours or the authors'. The architecture is read off the tensor shapes
/// and checked against the metadata.
pub fn load(path: &Path) -> Result<Loaded> {
    let size = std::fs::metadata(path)
        .map_err(|e| Error::io(path, e))?
        .len();
    if size > MAX_FILE_BYTES {
        return Err(Error::checkpoint(
            path,
            format!(
                "the file is {size} bytes; a checkpoint of the largest network (width {}, {} layers) in f64 takes less than {MAX_FILE_BYTES}: not a model file",
                crate::net::MAX_WIDTH,
                crate::net::MAX_LAYERS
            ),
        ));
    }
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    load_bytes(&bytes, path)
}

/// [`load`] from the bytes of a file; `path` names it in errors.
pub fn load_bytes(bytes: &[u8], path: &Path) -> Result<Loaded> {
    let st = SafeTensors::deserialize(bytes).map_err(|e| {
        Error::checkpoint(
            path,
            format!(
                "not a readable safetensors file ({e}); it may be truncated or of another format"
            ),
        )
    })?;
    let (_, header) = SafeTensors::read_metadata(bytes)
        .map_err(|e| Error::checkpoint(path, format!("unreadable header: {e}")))?;
    let metadata = header.metadata().clone().unwrap_or_default();
    let first = st.tensor("W").map_err(|_| {
        Error::checkpoint(
            path,
            "missing tensor `W` (initial layer weights, 5 x width): not a DGM network",
        )
    })?;
    if first.shape().len() != 2 || first.shape()[0] != INPUTS {
        return Err(Error::checkpoint(
            path,
            format!(
                "tensor `W` has shape {:?}, expected [5, width]",
                first.shape()
            ),
        ));
    }
    let width = first.shape()[1];
    let mut layers = 0;
    while st
        .tensor(&if layers == 0 {
            "Uz".to_string()
        } else {
            format!("Uz_{layers}")
        })
        .is_ok()
    {
        layers += 1;
    }
    if layers == 0 {
        return Err(Error::checkpoint(
            path,
            "missing tensor `Uz` (first DGM layer): not a DGM network",
        ));
    }
    let mut arch = Architecture {
        width,
        layers,
        output: Output::Value,
    };
    arch.validate()
        .map_err(|e| Error::checkpoint(path, e.to_string()))?;
    // The shapes are the file's claim: it must hold at least 4 bytes (f32) per parameter
    // before anything is allocated for them.
    let count = arch.parameter_count();
    if count.saturating_mul(4) > bytes.len() {
        return Err(Error::checkpoint(
            path,
            format!(
                "the tensor shapes claim a network of width {width} and {layers} layers ({count} parameters), but the file holds only {} bytes: it is truncated or not a DGM network",
                bytes.len()
            ),
        ));
    }
    for (key, known) in [
        ("auv_dgm.format", &[FORMAT][..]),
        ("auv_dgm.precision", &["f32", "f64"][..]),
    ] {
        if let Some(v) = metadata.get(key)
            && !known.contains(&v.as_str())
        {
            return Err(Error::checkpoint(
                path,
                format!(
                    "metadata field `{key}` = `{v}` is not one this version reads ({}); a newer auv-dgm may have written it",
                    known.join(", ")
                ),
            ));
        }
    }
    let mut params = vec![0.0f64; count];
    for t in arch.tensors() {
        let view = st.tensor(&t.name).map_err(|_| {
            Error::checkpoint(
                path,
                format!("missing tensor `{}` of shape {:?}", t.name, t.shape),
            )
        })?;
        let vals = read_floats(path, &t.name, &view, &t.shape)?;
        params[t.offset..t.offset + vals.len()].copy_from_slice(&vals);
    }
    let net = DgmNet::from_params(arch, params)?;
    let config = match metadata.get("auv_dgm.config") {
        Some(text) => {
            let c = Config::from_toml(text, path).map_err(|e| {
                Error::checkpoint(
                    path,
                    format!("metadata field `auv_dgm.config` is invalid: {e}"),
                )
            })?;
            if (c.network.width, c.network.layers) != (width, layers) {
                return Err(Error::checkpoint(
                    path,
                    format!(
                        "metadata field `auv_dgm.config` says network {:?} but the tensors are {arch:?}",
                        c.network
                    ),
                ));
            }
            Some(c)
        }
        None => None,
    };
    // The output form is not in the tensors: our metadata says it (the authors': plain value).
    let net = match &config {
        Some(c) => {
            arch.output = c.architecture().output;
            DgmNet { arch, ..net }
        }
        None => net,
    };
    let num = |key: &str| -> Result<f64> {
        match metadata.get(key) {
            None => Ok(0.0),
            Some(s) => s
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite() && *v >= 0.0)
                .ok_or_else(|| {
                    Error::checkpoint(
                        path,
                        format!("metadata field `{key}` = `{s}` is not a number >= 0"),
                    )
                }),
        }
    };
    let step = match metadata.get("auv_dgm.step") {
        None => 0,
        Some(v) => v.parse::<u64>().map_err(|_| {
            Error::checkpoint(
                path,
                format!("metadata field `auv_dgm.step` = `{v}` is not a whole number of steps"),
            )
        })?,
    };
    let seconds = num("auv_dgm.seconds")?;
    let n = arch.parameter_count();
    let adam = match (st.tensor("adam.m"), st.tensor("adam.v")) {
        (Ok(m), Ok(v)) => Some(AdamState {
            m: read_floats(path, "adam.m", &m, &[n])?,
            v: {
                let v = read_floats(path, "adam.v", &v, &[n])?;
                if let Some(i) = v.iter().position(|x| *x < 0.0) {
                    return Err(Error::checkpoint(
                        path,
                        format!(
                            "tensor `adam.v` (Adam's second moments, never negative) holds {} at flat index {i}",
                            v[i]
                        ),
                    ));
                }
                v
            },
            average: match st.tensor("adam.average") {
                Ok(a) => read_floats(path, "adam.average", &a, &[n])?,
                Err(_) => Vec::new(),
            },
        }),
        _ => None,
    };
    Ok(Loaded {
        net,
        info: ModelInfo {
            config,
            step,
            seconds,
            metadata,
        },
        adam,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Preset;
    use crate::model::disturbance::DisturbanceName;
    use rand::SeedableRng;

    fn tmp(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("auv_ckpt_{}_{name}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d.join("model.safetensors")
    }

    #[test]
    fn round_trip_f32_and_f64_with_adam() {
        let cfg = Config::preset(Preset::Quick, DisturbanceName::Current);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let net: DgmNet<f32> = DgmNet::glorot(cfg.architecture(), &mut rng);
        let adam = AdamState {
            m: vec![0.25f32; net.params.len()],
            v: vec![0.5f32; net.params.len()],
            average: vec![-0.75f32; net.params.len()],
        };
        let p = tmp("rt");
        save(&p, &net, &cfg, 42, 1.5, Some(&adam)).unwrap();
        let l = load(&p).unwrap();
        assert_eq!(l.net.cast::<f32>().params, net.params);
        assert_eq!(l.info.config.as_ref(), Some(&cfg));
        assert_eq!(l.info.step, 42);
        let a = l.adam.unwrap();
        assert_eq!((a.m[7], a.average[9]), (0.25, -0.75));
        let net64: DgmNet<f64> = DgmNet::glorot(cfg.architecture(), &mut rng);
        save(&p, &net64, &cfg, 1, 0.0, None).unwrap();
        let l = load(&p).unwrap();
        assert_eq!(l.net.params, net64.params);
        assert!(l.adam.is_none());
    }

    #[test]
    fn bad_files_name_the_problem() {
        let cfg = Config::preset(Preset::Quick, DisturbanceName::Swirl);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
        let net: DgmNet<f32> = DgmNet::glorot(cfg.architecture(), &mut rng);
        let p = tmp("bad");
        save(&p, &net, &cfg, 0, 0.0, None).unwrap();
        let bytes = std::fs::read(&p).unwrap();
        // Truncated.
        std::fs::write(&p, &bytes[..bytes.len() / 2]).unwrap();
        let e = load(&p).unwrap_err().to_string();
        assert!(
            e.contains("model.safetensors") && e.contains("truncated"),
            "{e}"
        );
        // Missing file.
        let e = load(&p.with_file_name("nope.safetensors"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("nope.safetensors"), "{e}");
        // Non-finite parameter.
        let mut bad = net.clone();
        bad.params[bad.layout.layers[1].w[2] + 3] = f32::NAN;
        save(&p, &bad, &cfg, 0, 0.0, None).unwrap();
        let e = load(&p).unwrap_err().to_string();
        assert!(e.contains("`Wr_1`") && e.contains("non-finite"), "{e}");
        // Wrong shape: a network whose metadata claims another architecture.
        let mut other = cfg.clone();
        other.network.width = 10;
        save(&p, &net, &other, 0, 0.0, None).unwrap();
        let e = load(&p).unwrap_err().to_string();
        assert!(e.contains("auv_dgm.config"), "{e}");
        std::fs::remove_dir_all(p.parent().unwrap()).unwrap();
    }

    /// Files that claim more than they hold, or metadata this version cannot trust, are refused
    /// with the field named, before anything is sized by them.
    #[test]
    fn hostile_files_are_refused_before_anything_is_sized_by_them() {
        // Shapes that claim the largest network (width 1024, 16 layers: 68 million parameters,
        // 272 MB in f32) in a 20 kB file; and shapes beyond the largest.
        let claim = |width: usize, layers: usize| {
            let w = vec![0u8; 5 * width * 4];
            let one = vec![0u8; 4];
            let mut views = vec![(
                "W".to_string(),
                TensorView::new(Dtype::F32, vec![5, width], &w).unwrap(),
            )];
            for l in 0..layers {
                let name = if l == 0 {
                    "Uz".into()
                } else {
                    format!("Uz_{l}")
                };
                views.push((name, TensorView::new(Dtype::F32, vec![1, 1], &one).unwrap()));
            }
            let bytes = safetensors::serialize(views, None).unwrap();
            load_bytes(&bytes, Path::new("huge.safetensors"))
                .unwrap_err()
                .to_string()
        };
        let e = claim(1024, 16);
        assert!(e.contains("huge.safetensors") && e.contains("claim"), "{e}");
        let e = claim(4096, 64);
        assert!(e.contains("network.width") && e.contains("1024"), "{e}");
        // A file larger than any model (sparse: no disk used) is refused before it is read.
        let big = tmp("big");
        std::fs::File::create(&big)
            .unwrap()
            .set_len(MAX_FILE_BYTES + 1)
            .unwrap();
        let e = load(&big).unwrap_err().to_string();
        assert!(e.contains("bytes") && e.contains("not a model file"), "{e}");
        std::fs::remove_dir_all(big.parent().unwrap()).unwrap();
        // Metadata: a step that is not a whole number, an unknown format, negative moments.
        let cfg = Config::preset(Preset::Quick, DisturbanceName::Swirl);
        let mut small = cfg.clone();
        small.network.width = 4;
        small.network.layers = 1;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let net: DgmNet<f32> = DgmNet::glorot(small.architecture(), &mut rng);
        let p = tmp("hostile");
        let n = net.params.len();
        let mut adam = AdamState::<f32>::zeros(n);
        adam.v[7] = -1.0;
        save(&p, &net, &small, 3, 1.0, Some(&adam)).unwrap();
        let e = load(&p).unwrap_err().to_string();
        assert!(e.contains("adam.v") && e.contains("index 7"), "{e}");
        save(&p, &net, &small, 3, 1.0, None).unwrap();
        let good = std::fs::read(&p).unwrap();
        let st = SafeTensors::deserialize(&good).unwrap();
        let (_, header) = SafeTensors::read_metadata(&good).unwrap();
        for (key, value) in [
            ("auv_dgm.step", "1e300"),
            ("auv_dgm.format", "auv-dgm/9"),
            ("auv_dgm.precision", "f16"),
        ] {
            let mut meta = header.metadata().clone().unwrap();
            meta.insert(key.to_string(), value.to_string());
            let bytes = safetensors::serialize(st.tensors(), Some(meta)).unwrap();
            let e = load_bytes(&bytes, &p).unwrap_err().to_string();
            assert!(e.contains(key) && e.contains(value), "{key}: {e}");
        }
        std::fs::remove_dir_all(p.parent().unwrap()).unwrap();
    }
}
