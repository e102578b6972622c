#![allow(clippy::unwrap_used, clippy::expect_used)]
//! The engine against transformers' reference outputs for the tiny random-weight
//! checkpoint in `tests/data` (made by `tests/data/make_fixture.py`): processor pixels,
//! prompt ids, first-step logits and 8 greedy tokens, with and without the PEFT adapter.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use ego_qwen3vl::{Config, Content, Engine, GenerateOptions, LoadOptions, Message};

fn data() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data")
}

fn reference() -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(data().join("reference.json")).unwrap()).unwrap()
}

fn tensors() -> std::collections::HashMap<String, candle_core::Tensor> {
    candle_core::safetensors::load(
        data().join("reference.safetensors"),
        &candle_core::Device::Cpu,
    )
    .unwrap()
}

fn image(name: &str) -> Arc<image::RgbImage> {
    Arc::new(image::open(data().join(name)).unwrap().to_rgb8())
}

fn messages(r: &serde_json::Value) -> Vec<Message> {
    let parts = r["messages"][0]["content"].as_array().unwrap();
    let mut images = r["images"].as_array().unwrap().iter();
    let content = parts
        .iter()
        .map(|p| match p["type"].as_str().unwrap() {
            "text" => Content::Text(p["text"].as_str().unwrap().to_string()),
            _ => Content::Image(image(images.next().unwrap().as_str().unwrap())),
        })
        .collect();
    vec![Message::parts("user", content)]
}

fn engine(lora: bool) -> Engine {
    let options = LoadOptions {
        lora: lora.then(|| data().join("tiny-lora")),
        ..LoadOptions::default()
    };
    Engine::load(&data().join("tiny"), &options).unwrap()
}

#[test]
fn processor_pixels_and_grids_match_transformers() {
    let r = reference();
    let e = engine(false);
    let mut rows: Vec<f32> = Vec::new();
    let mut grids = Vec::new();
    let mut row_len = 0;
    for (i, name) in r["images"].as_array().unwrap().iter().enumerate() {
        let p = e
            .processor()
            .process(&image(name.as_str().unwrap()), i)
            .unwrap();
        row_len = p.row_len();
        grids.push(p.grid_thw.to_vec());
        rows.extend_from_slice(&p.pixel_values);
    }
    let want_grids: Vec<Vec<usize>> = serde_json::from_value(r["image_grid_thw"].clone()).unwrap();
    assert_eq!(grids, want_grids);
    assert_eq!(
        vec![rows.len() / row_len, row_len],
        serde_json::from_value::<Vec<usize>>(r["pixel_shape"].clone()).unwrap()
    );
    let t = tensors();
    let want: Vec<Vec<f32>> = t["pixel_rows"].to_vec2().unwrap();
    let sampled: Vec<usize> = serde_json::from_value(r["pixel_rows"].clone()).unwrap();
    let mut max_err = 0f32;
    for (k, &row) in sampled.iter().enumerate() {
        for (a, b) in rows[row * row_len..(row + 1) * row_len]
            .iter()
            .zip(&want[k])
        {
            max_err = max_err.max((a - b).abs());
        }
    }
    eprintln!("pixel max abs err {max_err:e}");
    assert!(max_err <= 1e-6, "pixel max abs err {max_err}");
    let sum: f64 = rows.iter().map(|&v| f64::from(v)).sum();
    let abs: f64 = rows.iter().map(|&v| f64::from(v).abs()).sum();
    assert!(
        (sum - r["pixel_sum"].as_f64().unwrap()).abs() < 1e-2,
        "sum {sum}"
    );
    assert!(
        (abs - r["pixel_abs_sum"].as_f64().unwrap()).abs() < 1e-2,
        "abs sum {abs}"
    );
}

#[test]
fn prompt_text_and_token_ids_match_transformers() {
    let r = reference();
    let e = engine(false);
    let m = messages(&r);
    assert_eq!(e.render(&m).unwrap(), r["text"].as_str().unwrap());
    let p = e.prepare(&m).unwrap();
    let want: Vec<u32> = serde_json::from_value(r["input_ids"].clone()).unwrap();
    assert_eq!(p.input_ids, want);
    assert_eq!(p.grids, vec![[1, 16, 20], [1, 30, 40]]);
}

fn check_logits_and_greedy(lora: bool) {
    let r = reference();
    let mut e = engine(lora);
    let m = messages(&r);
    let p = e.prepare(&m).unwrap();
    let key = if lora { "logits_lora" } else { "logits_base" };
    let want: Vec<f32> = tensors()[key].to_vec1().unwrap();
    let got = e.first_logits(&p).unwrap();
    assert_eq!(got.len(), want.len());
    let err = max_abs_diff(&got, &want);
    eprintln!("{key}: max abs err {err:e}");
    assert!(err <= 1e-3, "{key}: max abs err {err}");
    let options = GenerateOptions {
        max_new_tokens: 8,
        temperature: 0.0,
        stop_at_eos: false,
        ..GenerateOptions::default()
    };
    let g = e.generate_prompt(&p, &options).unwrap();
    let key = if lora { "greedy_lora" } else { "greedy_base" };
    let want: Vec<u32> = serde_json::from_value(r[key].clone()).unwrap();
    assert_eq!(g.tokens, want, "{key}");
    assert_eq!(g.prompt_tokens, 450);
    assert_eq!(g.image_tokens, vec![80, 300]);
    // The same request again reuses the KV cache buffers and the cached vision features.
    let again = e.generate_prompt(&p, &options).unwrap();
    assert_eq!(again.tokens, want);
    assert_eq!(again.timings.images_cached, 2);
    assert_eq!(again.timings.images_encoded, 0);
}

#[test]
fn logits_and_greedy_tokens_match_transformers() {
    check_logits_and_greedy(false);
}

#[test]
fn logits_and_greedy_tokens_match_transformers_with_lora() {
    let e = engine(true);
    // all-linear: every vision, merger and text projection (18 vision + 21 text here).
    assert_eq!(e.merged_modules(), 39);
    drop(e);
    check_logits_and_greedy(true);
}

#[test]
fn config_forms_of_4_57_and_5_x_agree() {
    let new = Config::from_json(&std::fs::read_to_string(data().join("tiny/config.json")).unwrap())
        .unwrap();
    let old = Config::from_json(&std::fs::read_to_string(data().join("config_4_57.json")).unwrap())
        .unwrap();
    for c in [&new, &old] {
        assert!((c.text_config.rope_theta() - 5e6).abs() < 1e-6);
        assert_eq!(c.text_config.mrope_section(), vec![6, 5, 5]);
        assert!(c.tied_embeddings());
    }
}

/// A copy of the fixture checkpoint in a fresh temp folder, edited by `edit`.
fn edited_copy(name: &str, edit: impl FnOnce(&Path)) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ego-qwen3vl-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    for entry in std::fs::read_dir(data().join("tiny")).unwrap() {
        let p = entry.unwrap().path();
        std::fs::copy(&p, dir.join(p.file_name().unwrap())).unwrap();
    }
    edit(&dir);
    dir
}

fn load_err(dir: &Path, lora: Option<PathBuf>) -> String {
    let options = LoadOptions {
        lora,
        ..LoadOptions::default()
    };
    Engine::load(dir, &options).unwrap_err().to_string()
}

fn edit_json(path: &Path, f: impl FnOnce(&mut serde_json::Value)) {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    f(&mut v);
    std::fs::write(path, v.to_string()).unwrap();
}

#[test]
fn load_errors_name_the_file_the_architecture_and_the_tensor() {
    let d = edited_copy("no-tokenizer", |d| {
        std::fs::remove_file(d.join("tokenizer.json")).unwrap();
    });
    let e = load_err(&d, None);
    assert!(
        e.contains("missing tokenizer") && e.contains("tokenizer.json"),
        "{e}"
    );

    let d = edited_copy("no-shard", |d| {
        std::fs::remove_file(d.join("model-00002-of-00002.safetensors")).unwrap();
    });
    let e = load_err(&d, None);
    assert!(e.contains("model-00002-of-00002.safetensors"), "{e}");

    let d = edited_copy("llama", |d| {
        edit_json(&d.join("config.json"), |v| {
            v["architectures"] = serde_json::json!(["LlamaForCausalLM"]);
        });
    });
    let e = load_err(&d, None);
    assert!(e.contains("LlamaForCausalLM"), "{e}");

    let d = edited_copy("shape", |d| {
        edit_json(&d.join("config.json"), |v| {
            v["vision_config"]["intermediate_size"] = 100.into();
        });
    });
    let e = load_err(&d, None);
    assert!(
        e.contains("model.visual.blocks.0.mlp.linear_fc1.weight") && e.contains("[100, 32]"),
        "{e}"
    );
}

#[test]
fn adapters_with_dora_or_for_another_base_are_refused() {
    let tiny = data().join("tiny");
    let dir = std::env::temp_dir().join(format!("ego-qwen3vl-{}-adapters", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let make = |name: &str, config: serde_json::Value, tensors: Vec<(&str, Vec<usize>)>| {
        let d = dir.join(name);
        std::fs::create_dir_all(&d).unwrap();
        std::fs::write(d.join("adapter_config.json"), config.to_string()).unwrap();
        let map: std::collections::HashMap<String, candle_core::Tensor> = tensors
            .into_iter()
            .map(|(n, s)| {
                (
                    n.to_string(),
                    candle_core::Tensor::zeros(
                        s,
                        candle_core::DType::F32,
                        &candle_core::Device::Cpu,
                    )
                    .unwrap(),
                )
            })
            .collect();
        candle_core::safetensors::save(&map, d.join("adapter_model.safetensors")).unwrap();
        d
    };
    let lora = serde_json::json!({"peft_type": "LORA", "r": 4, "lora_alpha": 8});
    let q = "base_model.model.model.language_model.layers.0.self_attn.q_proj";
    let d = make(
        "dora",
        serde_json::json!({"peft_type": "LORA", "r": 4, "lora_alpha": 8, "use_dora": true}),
        vec![],
    );
    assert!(load_err(&tiny, Some(d)).contains("DoRA"));
    let d = make(
        "saved",
        serde_json::json!({"r": 4, "lora_alpha": 8, "modules_to_save": ["lm_head"]}),
        vec![],
    );
    assert!(load_err(&tiny, Some(d)).contains("modules_to_save"));
    let a = format!("{q}.lora_A.weight");
    let b = format!("{q}.lora_B.weight");
    let d = make(
        "wide",
        lora.clone(),
        vec![(&a, vec![4, 99]), (&b, vec![128, 4])],
    );
    let e = load_err(&tiny, Some(d));
    assert!(
        e.contains("another base model") && e.contains("q_proj"),
        "{e}"
    );
    let a = "base_model.model.model.language_model.layers.7.mlp.up_proj.lora_A.weight";
    let b = "base_model.model.model.language_model.layers.7.mlp.up_proj.lora_B.weight";
    let d = make("deep", lora, vec![(a, vec![4, 64]), (b, vec![128, 4])]);
    let e = load_err(&tiny, Some(d));
    assert!(
        e.contains("layers.7.mlp.up_proj") && e.contains("does not have"),
        "{e}"
    );
}

#[test]
fn a_4_57_config_loads_the_same_model() {
    let d = edited_copy("config-4-57", |d| {
        std::fs::copy(data().join("config_4_57.json"), d.join("config.json")).unwrap();
    });
    let mut e = Engine::load(&d, &LoadOptions::default()).unwrap();
    let p = e.prepare(&messages(&reference())).unwrap();
    let want: Vec<f32> = tensors()["logits_base"].to_vec1().unwrap();
    let got = e.first_logits(&p).unwrap();
    let err = max_abs_diff(&got, &want);
    assert!(err <= 1e-3, "max abs err {err}");
}

#[test]
fn seeded_sampling_repeats_and_stops_within_the_budget() {
    let r = reference();
    let mut e = engine(true);
    let m = messages(&r);
    let options = GenerateOptions {
        max_new_tokens: 12,
        temperature: 0.9,
        top_p: 0.95,
        top_k: 50,
        seed: 42,
        stop_at_eos: true,
    };
    let a = e.generate(&m, &options).unwrap();
    let b = e.generate(&m, &options).unwrap();
    assert_eq!(a.tokens, b.tokens);
    assert!(a.tokens.len() <= 12);
    assert!(a.tokens.iter().all(|t| !e.stop_ids().contains(t)));
    let c = e
        .generate(
            &m,
            &GenerateOptions {
                seed: 43,
                ..options
            },
        )
        .unwrap();
    assert!(c.tokens.len() <= 12);
}

#[test]
fn native_policy_reports_engine_failures_as_engine_errors() {
    use ego_policy::Policy;
    let mut memory = ego_context::EpisodeMemory::new("Go to the door");
    memory
        .push_frame(
            0.0,
            image::RgbImage::from_pixel(64, 48, image::Rgb([90, 120, 150])),
        )
        .unwrap();
    let sample = memory.sample().unwrap();
    let options = GenerateOptions {
        temperature: f64::NAN,
        ..GenerateOptions::default()
    };
    let mut policy = ego_qwen3vl::NativePolicy::new(engine(false), options);
    match policy.decide(&sample) {
        Err(ego_policy::Error::Engine { model, source }) => {
            assert_eq!(model, "tiny");
            let message = source.to_string();
            assert!(message.contains("temperature"), "{message}");
        }
        other => panic!("expected an engine error, got {other:?}"),
    }
}

#[test]
fn streamed_pieces_make_the_answer_and_a_false_return_stops() {
    let r = reference();
    let mut e = engine(true);
    let m = messages(&r);
    for options in [
        GenerateOptions {
            max_new_tokens: 8,
            temperature: 0.0,
            ..GenerateOptions::default()
        },
        GenerateOptions {
            max_new_tokens: 24,
            temperature: 1.5,
            seed: 7,
            ..GenerateOptions::default()
        },
    ] {
        let mut pieces: Vec<String> = Vec::new();
        let g = e
            .generate_streaming(&m, &options, &mut |t| {
                pieces.push(t.to_string());
                true
            })
            .unwrap();
        assert_eq!(pieces.concat(), g.text, "{pieces:?}");
        assert!(
            pieces
                .iter()
                .all(|p| !p.is_empty() && !p.contains('\u{fffd}'))
        );
        assert_eq!(g.tokens, e.generate(&m, &options).unwrap().tokens);
    }
    let mut calls = 0;
    let g = e
        .generate_streaming(
            &m,
            &GenerateOptions {
                max_new_tokens: 24,
                temperature: 1.5,
                seed: 7,
                stop_at_eos: false,
                ..GenerateOptions::default()
            },
            &mut |_| {
                calls += 1;
                false
            },
        )
        .unwrap();
    assert!(
        g.tokens.len() < 24,
        "stopped after the first piece: {}",
        g.tokens.len()
    );
    assert!(calls >= 1);
}

#[test]
fn f16_and_f32_copies_of_the_checkpoint_give_the_reference_logits() {
    use candle_core::DType;
    let r = reference();
    let want: Vec<f32> = tensors()["logits_base"].to_vec1().unwrap();
    let m = messages(&r);
    for dtype in [DType::F16, DType::F32] {
        let dir = edited_copy(&format!("{dtype:?}"), |dir| {
            for entry in std::fs::read_dir(dir).unwrap() {
                let p = entry.unwrap().path();
                if p.extension().is_some_and(|e| e == "safetensors") {
                    let converted: std::collections::HashMap<String, candle_core::Tensor> =
                        candle_core::safetensors::load(&p, &candle_core::Device::Cpu)
                            .unwrap()
                            .into_iter()
                            .map(|(k, t)| (k, t.to_dtype(dtype).unwrap()))
                            .collect();
                    candle_core::safetensors::save(&converted, &p).unwrap();
                }
            }
        });
        let mut e = Engine::load(&dir, &LoadOptions::default()).unwrap();
        let got = e.first_logits(&e.prepare(&m).unwrap()).unwrap();
        let err = max_abs_diff(&got, &want);
        eprintln!("{dtype:?} checkpoint: max abs err {err:e}");
        // bf16 → f16 is exact for the fixture's weights bar the smallest (subnormal) ones.
        assert!(err <= 1e-3, "{dtype:?}: max abs err {err}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}

#[test]
fn bf16_on_the_cpu_keeps_the_matrices_in_bf16_and_gives_the_f32_answer() {
    use candle_core::DType;
    let r = reference();
    let m = messages(&r);
    let options = LoadOptions {
        dtype: Some(DType::BF16),
        ..LoadOptions::default()
    };
    let mut e = Engine::load(&data().join("tiny"), &options).unwrap();
    assert_eq!(e.dtype(), DType::F32, "computed in f32");
    assert_eq!(e.matrix_dtype(), DType::BF16, "stored in bf16");
    let mut f32_engine = engine(false);
    let p = e.prepare(&m).unwrap();
    let got = e.first_logits(&p).unwrap();
    let f32_logits = f32_engine.first_logits(&p).unwrap();
    // The fixture's checkpoint is bf16: widening its matrices is exact, so only the
    // order of the sums differs from f32 weights.
    let err = max_abs_diff(&got, &f32_logits);
    eprintln!("bf16 matrices against f32 ones: max abs logit difference {err:e}");
    assert!(err <= 1e-4, "max abs difference {err}");
    let want: Vec<f32> = tensors()["logits_base"].to_vec1().unwrap();
    let to_reference = max_abs_diff(&got, &want);
    assert!(to_reference <= 1e-3, "against transformers: {to_reference}");
    let options = GenerateOptions {
        max_new_tokens: 8,
        temperature: 0.0,
        stop_at_eos: false,
        ..GenerateOptions::default()
    };
    let g = e.generate_prompt(&p, &options).unwrap();
    let want: Vec<u32> = serde_json::from_value(r["greedy_base"].clone()).unwrap();
    assert_eq!(g.tokens, want);
}

#[test]
fn episode_seeds_make_runs_differ_and_reruns_repeat() {
    // Regression: the engine was reseeded with 0 on every call, so three runs of
    // `bench --policy native` at temperature 0.2 were one run three times.
    use ego_policy::Policy;
    let mut memory = ego_context::EpisodeMemory::new("Go to the door");
    memory
        .push_frame(
            0.0,
            image::RgbImage::from_pixel(64, 48, image::Rgb([90, 120, 150])),
        )
        .unwrap();
    let sample = memory.sample().unwrap();
    // The random-weight fixture is nearly uniform: temperature 1 makes draws differ.
    let options = GenerateOptions {
        temperature: 1.0,
        max_new_tokens: 6,
        ..GenerateOptions::default()
    };
    let mut policy = ego_qwen3vl::NativePolicy::new(engine(false), options);
    let mut episode = |seed: u64| {
        policy.begin_episode(seed);
        let first = policy.decide(&sample).unwrap().raw;
        let second = policy.decide(&sample).unwrap().raw;
        (first, second)
    };
    let (a1, a2) = episode(1);
    let (b1, _) = episode(2);
    let (c1, c2) = episode(1);
    assert_eq!((&a1, &a2), (&c1, &c2), "a rerun with the same seed repeats");
    assert_ne!(a1, b1, "another episode seed draws other tokens");
    assert_ne!(a1, a2, "each step has its own seed");
}

#[test]
fn encoded_frames_answer_as_decoded_ones_and_hit_the_cache_by_their_bytes() {
    let mut memory = ego_context::EpisodeMemory::new("Go to the door");
    for k in 0..3u8 {
        memory
            .push_frame(
                f64::from(k),
                image::RgbImage::from_fn(96, 72, |x, y| {
                    image::Rgb([x as u8 * 2, y as u8 * 3, k * 60])
                }),
            )
            .unwrap();
        memory
            .record_actions(&ego_action::parse("Turn left 10 degrees").unwrap())
            .unwrap();
    }
    let sample = memory.sample().unwrap();
    let encoded = ego_qwen3vl::sample_messages(
        &sample,
        &ego_context::Prompt::default(),
        &ego_context::ImageOptions::default(),
    )
    .unwrap();
    // The same frames decoded up front, as a chat request brings them.
    let decoded: Vec<Message> = encoded
        .iter()
        .map(|m| match &m.content {
            ego_qwen3vl::MessageContent::Parts(parts) => Message::parts(
                m.role.clone(),
                parts
                    .iter()
                    .map(|p| match p {
                        Content::Encoded(e) => Content::Image(Arc::new(
                            image::load_from_memory(e.jpeg()).unwrap().to_rgb8(),
                        )),
                        other => other.clone(),
                    })
                    .collect(),
            ),
            ego_qwen3vl::MessageContent::Text(_) => m.clone(),
        })
        .collect();
    let options = GenerateOptions {
        max_new_tokens: 4,
        temperature: 0.0,
        ..GenerateOptions::default()
    };
    let mut e = engine(false);
    let a = e.generate(&encoded, &options).unwrap();
    let n = a.image_tokens.len();
    assert!(n >= 3, "{n} images");
    assert_eq!(a.timings.images_encoded, n);
    let again = e.generate(&encoded, &options).unwrap();
    assert_eq!(
        (again.timings.images_cached, again.timings.images_encoded),
        (n, 0)
    );
    assert_eq!(again.tokens, a.tokens);
    let mut fresh = engine(false);
    let b = fresh.generate(&decoded, &options).unwrap();
    assert_eq!(
        b.tokens, a.tokens,
        "encoded and decoded frames give the same answer"
    );
    assert_eq!(b.prompt_tokens, a.prompt_tokens);
}

#[test]
fn frames_encoded_in_one_batch_answer_as_frames_encoded_alone() {
    // Frames of one size run their vision attention as one batch; each must still see
    // only its own patches. Five frames: two history frames of one size, three recent
    // ones of another.
    let mut memory = ego_context::EpisodeMemory::new("Go to the door");
    for k in 0..5u8 {
        let frame = image::RgbImage::from_fn(96, 72, |x, y| {
            image::Rgb([(x as u8).wrapping_mul(k + 2), y as u8 * 3, k * 50])
        });
        memory.push_frame(f64::from(k), frame).unwrap();
        memory
            .record_actions(&ego_action::parse("Move forward 0.2 meters").unwrap())
            .unwrap();
    }
    let messages = ego_qwen3vl::sample_messages(
        &memory.sample().unwrap(),
        &ego_context::Prompt::default(),
        &ego_context::ImageOptions::default(),
    )
    .unwrap();
    let frames: Vec<Content> = (messages.iter())
        .flat_map(|m| match &m.content {
            ego_qwen3vl::MessageContent::Parts(parts) => parts.clone(),
            ego_qwen3vl::MessageContent::Text(_) => Vec::new(),
        })
        .filter(|p| matches!(p, Content::Encoded(_)))
        .collect();
    assert_eq!(frames.len(), 5);
    let options = GenerateOptions {
        max_new_tokens: 3,
        temperature: 0.0,
        ..GenerateOptions::default()
    };
    let mut batched = engine(false);
    let a = batched.generate(&messages, &options).unwrap();
    assert_eq!(a.timings.images_encoded, 5);
    let sizes: std::collections::BTreeSet<[usize; 3]> = a.grid_thw.iter().copied().collect();
    assert_eq!(sizes.len(), 2, "two frame sizes: {:?}", a.grid_thw);
    let mut alone = engine(false);
    for frame in &frames {
        let one = vec![Message::parts(
            "user",
            vec![Content::Text("Look:".into()), frame.clone()],
        )];
        assert_eq!(
            alone
                .generate(&one, &options)
                .unwrap()
                .timings
                .images_encoded,
            1
        );
    }
    let b = alone.generate(&messages, &options).unwrap();
    assert_eq!(
        b.timings.images_cached, 5,
        "every frame came from its own encoding"
    );
    assert_eq!(a.tokens, b.tokens);
    let ids =
        |g: &ego_qwen3vl::Generation| g.first_token_top.iter().map(|t| t.0).collect::<Vec<_>>();
    assert_eq!(ids(&a), ids(&b));
    let logits =
        |g: &ego_qwen3vl::Generation| g.first_token_top.iter().map(|t| t.1).collect::<Vec<_>>();
    let diff = max_abs_diff(&logits(&a), &logits(&b));
    assert!(diff < 1e-4, "batched and alone differ by {diff}");
}

/// Pillow 13's bicubic resize, both pass orders (`tests/data/make_resize_fixture.py`):
/// byte for byte.
#[test]
fn resizing_matches_pillow_in_either_pass_order() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/resize");
    let input = image::open(dir.join("input.png")).unwrap().to_rgb8();
    let mut checked = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_stem().unwrap().to_string_lossy().to_string();
        let Some((w, h)) = name.split_once('x') else {
            continue;
        };
        let (w, h): (u32, u32) = (w.parse().unwrap(), h.parse().unwrap());
        let want = image::open(&path).unwrap().to_rgb8();
        let got = ego_qwen3vl::resize_bicubic(&input, w, h);
        let worst = got
            .as_raw()
            .iter()
            .zip(want.as_raw())
            .map(|(a, b)| a.abs_diff(*b))
            .max()
            .unwrap();
        assert_eq!(worst, 0, "{name}: off by up to {worst} grey levels");
        checked += 1;
    }
    assert_eq!(checked, 8);
}

/// The largest absolute difference between two equally long runs of values.
fn max_abs_diff(a: &[f32], b: &[f32]) -> f32 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0f32, f32::max)
}
