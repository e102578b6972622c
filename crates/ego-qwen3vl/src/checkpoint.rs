//! Checkpoint folders: memory-mapped safetensors (single file or sharded), dtype
//! conversion, and the PEFT LoRA merge applied as each weight is loaded.

use std::cell::RefCell;
use std::collections::{BTreeSet, HashMap};
use std::path::{Path, PathBuf};

use candle_core::safetensors::MmapedSafetensors;
use candle_core::{DType, Device, Tensor};

use crate::config::{AdapterConfig, read_json};
use crate::error::{Error, Result};

/// The weights of one checkpoint, with an optional adapter folded in on access.
pub(crate) struct Weights {
    st: MmapedSafetensors,
    dtype: DType,
    /// The dtype of the linear layers' and the embedding's weights: `dtype`, except
    /// bf16 weights computed in f32 on the CPU ([`Weights::open`]).
    matrix_dtype: DType,
    device: Device,
    lora: Option<Lora>,
}

struct Lora {
    path: PathBuf,
    scale: f64,
    /// Module path (without `base_model.model.`) → (A, B).
    modules: HashMap<String, (Tensor, Tensor)>,
    used: RefCell<BTreeSet<String>>,
}

#[derive(serde::Deserialize)]
struct Index {
    weight_map: HashMap<String, String>,
}

fn shard_files(dir: &Path) -> Result<Vec<PathBuf>> {
    let single = dir.join("model.safetensors");
    if single.is_file() {
        return Ok(vec![single]);
    }
    let index = dir.join("model.safetensors.index.json");
    if !index.is_file() {
        return Err(Error::Missing {
            what: "weights (model.safetensors or model.safetensors.index.json)",
            path: dir.to_path_buf(),
        });
    }
    let index: Index = read_json(&index, "safetensors index")?;
    let names: BTreeSet<&String> = index.weight_map.values().collect();
    let mut files = Vec::new();
    for n in names {
        // A shard is a file of the checkpoint's folder: an index naming `/etc/…` or
        // `../…` would map any file the user can read.
        let mut parts = Path::new(n).components();
        if !matches!(
            (parts.next(), parts.next()),
            (Some(std::path::Component::Normal(_)), None)
        ) {
            return Err(Error::Unsupported(format!(
                "weight shard {n:?} in model.safetensors.index.json is not a file name of the checkpoint folder"
            )));
        }
        let p = dir.join(n);
        if !p.is_file() {
            return Err(Error::Missing {
                what: "weight shard",
                path: p,
            });
        }
        files.push(p);
    }
    Ok(files)
}

#[allow(unsafe_code)] // memory-mapping is unsafe only if the file changes while mapped; checkpoints are read-only inputs
fn mmap(files: &[PathBuf]) -> Result<MmapedSafetensors> {
    // SAFETY: the mapped files are not modified while the engine holds them.
    unsafe { MmapedSafetensors::multi(files) }.map_err(Error::from)
}

impl Weights {
    /// Maps the checkpoint in `dir` and, if given, loads the adapter in `lora`. Tensors
    /// come in `dtype`, the large matrices ([`Weights::matrix`]) in `matrix_dtype`.
    pub(crate) fn open(
        dir: &Path,
        lora: Option<&Path>,
        dtype: DType,
        matrix_dtype: DType,
        device: &Device,
    ) -> Result<Self> {
        let files = shard_files(dir)?;
        let st = mmap(&files)?;
        let lora = lora.map(Lora::open).transpose()?;
        Ok(Self {
            st,
            dtype,
            matrix_dtype,
            device: device.clone(),
            lora,
        })
    }

    /// Loads `name`, checks its shape, converts to the model dtype and adds the LoRA delta
    /// when the adapter targets the module.
    pub(crate) fn get(&self, name: &str, shape: &[usize]) -> Result<Tensor> {
        self.get_as(name, shape, self.dtype)
    }

    /// [`Weights::get`] for a linear layer's or the embedding's matrix, in the matrix
    /// dtype.
    pub(crate) fn matrix(&self, name: &str, shape: &[usize]) -> Result<Tensor> {
        self.get_as(name, shape, self.matrix_dtype)
    }

    fn get_as(&self, name: &str, shape: &[usize], dtype: DType) -> Result<Tensor> {
        let t = self.raw(name, shape)?;
        let t = match (&self.lora, name.strip_suffix(".weight")) {
            (Some(lora), Some(module)) => match lora.delta(module, shape)? {
                Some(delta) => (t.to_dtype(DType::F32)? + delta)?,
                None => t,
            },
            _ => t,
        };
        Ok(t.to_dtype(dtype)?.to_device(&self.device)?)
    }

    fn raw(&self, name: &str, shape: &[usize]) -> Result<Tensor> {
        let view = self
            .st
            .get(name)
            .map_err(|_| Error::weight(name, "not in the checkpoint"))?;
        if view.shape() != shape {
            return Err(Error::weight(
                name,
                format!("shape {:?}, expected {shape:?}", view.shape()),
            ));
        }
        Ok(self.st.load(name, &Device::Cpu)?)
    }

    /// Errors when the adapter holds modules that no loaded weight consumed (an adapter
    /// for another base, or a module this engine does not know).
    pub(crate) fn check_adapter_used(&self) -> Result<()> {
        let Some(lora) = &self.lora else {
            return Ok(());
        };
        let used = lora.used.borrow();
        if let Some(m) = lora.modules.keys().find(|m| !used.contains(*m)) {
            return Err(Error::Adapter {
                path: lora.path.clone(),
                message: format!("targets {m}, which this base model does not have"),
            });
        }
        Ok(())
    }

    /// How many modules the adapter changed.
    pub(crate) fn merged_modules(&self) -> usize {
        self.lora.as_ref().map_or(0, |l| l.used.borrow().len())
    }
}

const PREFIX: &str = "base_model.model.";

impl Lora {
    fn open(dir: &Path) -> Result<Self> {
        let config: AdapterConfig = read_json(&dir.join("adapter_config.json"), "adapter config")?;
        if let Some(why) = config.unsupported() {
            return Err(Error::Adapter {
                path: dir.to_path_buf(),
                message: why,
            });
        }
        let file = dir.join("adapter_model.safetensors");
        if !file.is_file() {
            return Err(Error::Missing {
                what: "adapter weights",
                path: file,
            });
        }
        let tensors = candle_core::safetensors::load(&file, &Device::Cpu)?;
        let mut a = HashMap::new();
        let mut b = HashMap::new();
        for (name, t) in tensors {
            let Some(rest) = name.strip_prefix(PREFIX) else {
                return Err(Error::Adapter {
                    path: dir.to_path_buf(),
                    message: format!("tensor {name} lacks the {PREFIX:?} prefix"),
                });
            };
            if let Some(m) = rest.strip_suffix(".lora_A.weight") {
                a.insert(m.to_string(), t.to_dtype(DType::F32)?);
            } else if let Some(m) = rest.strip_suffix(".lora_B.weight") {
                b.insert(m.to_string(), t.to_dtype(DType::F32)?);
            } else {
                return Err(Error::Adapter {
                    path: dir.to_path_buf(),
                    message: format!(
                        "tensor {name} is not a LoRA A/B weight (embeddings, DoRA magnitudes and saved modules are not supported)"
                    ),
                });
            }
        }
        let mut modules = HashMap::new();
        for (m, ta) in a {
            let Some(tb) = b.remove(&m) else {
                return Err(Error::Adapter {
                    path: dir.to_path_buf(),
                    message: format!("{m} has lora_A but no lora_B"),
                });
            };
            modules.insert(m, (ta, tb));
        }
        if let Some(m) = b.keys().next() {
            return Err(Error::Adapter {
                path: dir.to_path_buf(),
                message: format!("{m} has lora_B but no lora_A"),
            });
        }
        Ok(Self {
            path: dir.to_path_buf(),
            scale: config.scale(),
            modules,
            used: RefCell::new(BTreeSet::new()),
        })
    }

    /// scale · B·A for `module`, in f32, if the adapter targets it.
    fn delta(&self, module: &str, shape: &[usize]) -> Result<Option<Tensor>> {
        let Some((a, b)) = self.modules.get(module) else {
            return Ok(None);
        };
        let bad = |msg: String| Error::Adapter {
            path: self.path.clone(),
            message: format!("{module}: {msg} (an adapter for another base model?)"),
        };
        let &[out, inp] = shape else {
            return Err(bad(format!(
                "targets a weight of shape {shape:?}, not a linear layer"
            )));
        };
        let (ra, ia) = a.dims2()?;
        let (ob, rb) = b.dims2()?;
        if ia != inp || ob != out || ra != rb {
            return Err(bad(format!(
                "A is {ra}x{ia} and B is {ob}x{rb}, the weight is {out}x{inp}"
            )));
        }
        self.used.borrow_mut().insert(module.to_string());
        Ok(Some((b.matmul(a)? * self.scale)?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn regression_an_index_naming_a_shard_outside_the_folder_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        for name in [
            "../model-1.safetensors",
            "/etc/hostname",
            "sub/model-1.safetensors",
        ] {
            let index = serde_json::json!({"weight_map": {"lm_head.weight": name}});
            std::fs::write(
                dir.path().join("model.safetensors.index.json"),
                index.to_string(),
            )
            .unwrap();
            let e = shard_files(dir.path()).unwrap_err().to_string();
            assert!(
                e.contains("not a file name of the checkpoint folder"),
                "{name}: {e}"
            );
        }
        let index = serde_json::json!({"weight_map": {"lm_head.weight": "model-1.safetensors"}});
        std::fs::write(
            dir.path().join("model.safetensors.index.json"),
            index.to_string(),
        )
        .unwrap();
        std::fs::write(dir.path().join("model-1.safetensors"), b"").unwrap();
        assert_eq!(shard_files(dir.path()).unwrap().len(), 1);
    }
}
