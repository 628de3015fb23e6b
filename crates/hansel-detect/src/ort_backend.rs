//! onnxruntime through `ort` (`load-dynamic`): libonnxruntime.so is loaded at run
//! time from ORT_DYLIB_PATH (pip's onnxruntime wheel ships one under
//! site-packages/onnxruntime/capi/), so nothing is linked at build time.

use std::path::Path;
use std::sync::{Mutex, OnceLock};

use ort::environment::Environment;
use ort::session::Session;
use ort::value::TensorRef;

use crate::backend::{input_size, Backend, Loaded};
use crate::error::{DetectError, Result};

struct OrtBackend {
    session: Session,
    input_name: String,
    shape: [usize; 4],
}

/// onnxruntime allows one environment a process.
static ENV: OnceLock<std::result::Result<Environment, String>> = OnceLock::new();
static ENV_INIT: Mutex<()> = Mutex::new(());

fn environment() -> Result<Environment> {
    let _g = ENV_INIT.lock().unwrap_or_else(|p| p.into_inner());
    let env = ENV.get_or_init(|| {
        let lib = std::env::var("ORT_DYLIB_PATH")
            .ok()
            .filter(|s| !s.is_empty())
            .ok_or_else(|| {
                "ORT_DYLIB_PATH is not set: point it at libonnxruntime.so (pip install \
                 onnxruntime ships one in site-packages/onnxruntime/capi/)"
                    .to_owned()
            })?;
        ort::init_from(&lib)
            .map_err(|e| format!("loading {lib}: {e}"))?
            .with_name("hansel")
            .build()
            .map_err(|e| format!("onnxruntime environment: {e}"))
    });
    env.clone().map_err(DetectError::Inference)
}

pub(crate) fn load(path: &Path, size: Option<u32>) -> Result<Loaded> {
    let model_err = |e: String| DetectError::Model {
        path: path.to_owned(),
        msg: e,
    };
    let env = environment().map_err(|e| model_err(e.to_string()))?;
    let session = Session::builder(&env)
        .map_err(|e| model_err(e.to_string()))?
        .commit_from_file(path)
        .map_err(|e| model_err(e.to_string()))?;
    if session.inputs().len() != 1 || session.outputs().is_empty() {
        return Err(model_err(format!(
            "a YOLOv8 model has one input and one output, this one {} and {}",
            session.inputs().len(),
            session.outputs().len()
        )));
    }
    let names = session.metadata().ok().and_then(|m| m.custom("names"));
    let input = &session.inputs()[0];
    let declared: Option<Vec<usize>> = input.dtype().tensor_shape().and_then(|s| {
        s.iter()
            .map(|d| usize::try_from(*d).ok().filter(|d| *d > 0))
            .collect()
    });
    let shape = match (size, declared) {
        (Some(s), _) => vec![1, 3, s as usize, s as usize],
        (None, Some(d)) => d,
        (None, None) => vec![1, 3, 640, 640],
    };
    let (w, h) = input_size(&shape)?;
    let output_shape: Option<Vec<usize>> =
        session.outputs()[0].dtype().tensor_shape().and_then(|s| {
            s.iter()
                .map(|d| usize::try_from(*d).ok().filter(|d| *d > 0))
                .collect()
        });
    Ok(Loaded {
        input_w: w,
        input_h: h,
        output_shape,
        names,
        backend: Box::new(OrtBackend {
            input_name: input.name().to_owned(),
            session,
            shape: [1, 3, h as usize, w as usize],
        }),
    })
}

impl Backend for OrtBackend {
    fn run(&mut self, input: &[f32], out: &mut Vec<f32>) -> Result<Vec<usize>> {
        let err = |e: ort::Error| DetectError::Inference(e.to_string());
        let t = TensorRef::from_array_view((self.shape, input)).map_err(err)?;
        let outputs = self
            .session
            .run(ort::inputs![self.input_name.as_str() => t])
            .map_err(err)?;
        let (shape, data) = outputs[0].try_extract_tensor::<f32>().map_err(err)?;
        out.clear();
        out.extend_from_slice(data);
        Ok(shape.iter().map(|d| (*d).max(0) as usize).collect())
    }
}
