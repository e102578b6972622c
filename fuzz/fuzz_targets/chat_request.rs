//! Fuzz the chat request parser `serve` runs on every body: it must never panic;
//! an error names what is wrong; a request it accepts serializes to JSON that parses
//! back to the same request; every image URL it carries decodes or is refused (within
//! a small pixel limit), never panics.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    match ego_context::ChatRequest::from_json(data) {
        Ok(req) => {
            let json = serde_json::to_vec(&req).expect("a request serializes");
            let again = ego_context::ChatRequest::from_json(&json).expect("its JSON parses");
            assert_eq!(
                serde_json::to_value(&again).unwrap(),
                serde_json::to_value(&req).unwrap()
            );
            for part in req.messages.iter().flat_map(|m| &m.content) {
                if let Some(url) = part.image_url() {
                    let _ = ego_context::decode_image_url(url, 1 << 16, "fuzz");
                }
            }
        }
        Err(e) => assert!(!e.to_string().is_empty()),
    }
});
