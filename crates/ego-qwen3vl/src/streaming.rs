//! The incremental text of a streamed answer, as transformers' `TextStreamer`
//! and TGI make it: tokens before `read` have been handed out; the text of
//! `prefix..read` is decoded again with the new tokens, and what it grew by is
//! handed out once it ends in whole characters (byte-level BPE may split one
//! character over tokens).

use crate::error::Result;

/// Where a stream stands in its tokens.
#[derive(Debug, Default)]
pub(crate) struct IncrementalText {
    prefix: usize,
    read: usize,
}

impl IncrementalText {
    /// The new whole-character text after `tokens` grew, if there is any yet.
    pub(crate) fn next(
        &mut self,
        tokens: &[u32],
        decode: impl Fn(&[u32]) -> Result<String>,
    ) -> Result<Option<String>> {
        let before = decode(&tokens[self.prefix..self.read])?;
        let now = decode(&tokens[self.prefix..])?;
        if now.len() > before.len()
            && now.is_char_boundary(before.len())
            && !now.ends_with('\u{fffd}')
        {
            (self.prefix, self.read) = (self.read, tokens.len());
            return Ok(Some(now[before.len()..].to_string()));
        }
        Ok(None)
    }

    /// What is left at the end of the answer, whole characters or not.
    pub(crate) fn finish(
        &self,
        tokens: &[u32],
        decode: impl Fn(&[u32]) -> Result<String>,
    ) -> Result<Option<String>> {
        let before = decode(&tokens[self.prefix..self.read])?;
        let now = decode(&tokens[self.prefix..])?;
        Ok(
            (now.len() > before.len() && now.is_char_boundary(before.len()))
                .then(|| now[before.len()..].to_string()),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_character_split_over_tokens_is_handed_out_whole() {
        // Tokens are bytes here: "é" is two of them.
        let decode = |t: &[u32]| {
            let bytes: Vec<u8> = t.iter().map(|&b| b as u8).collect();
            Ok(String::from_utf8_lossy(&bytes).into_owned())
        };
        let text = "a\u{e9}b";
        let mut s = IncrementalText::default();
        let mut tokens = Vec::new();
        let mut out = Vec::new();
        for b in text.bytes() {
            tokens.push(u32::from(b));
            if let Some(piece) = s.next(&tokens, decode).unwrap() {
                out.push(piece);
            }
        }
        assert_eq!(out, ["a", "\u{e9}", "b"]);
        assert_eq!(s.finish(&tokens, decode).unwrap(), None);
    }
}
