//! The few C functions of Debian's PocketSphinx 0.8+5prealpha (and its
//! sphinxbase) that the engine needs, declared by hand from
//! `/usr/include/pocketsphinx/*.h` and `/usr/include/x86_64-linux-gnu/sphinxbase/*.h`,
//! and [`Decoder`], a safe owner of one `ps_decoder_t`.
//!
//! This is the only module of the PocketSphinx engine that may use `unsafe`;
//! everything above it is safe code. The build script links the libraries
//! (`-lpocketsphinx -lsphinxbase -lsphinxad`) through pkg-config.

#![allow(unsafe_code)]

use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::marker::{PhantomData, PhantomPinned};
use std::ptr::{self, NonNull};
use std::sync::{Mutex, Once, PoisonError};

/// Declares an opaque C type: only ever used behind a pointer, never built,
/// moved or shared from Rust (the marker makes it neither `Send`, `Sync` nor
/// `Unpin`).
macro_rules! opaque_c_type {
    ($(#[$doc:meta])* $name:ident) => {
        $(#[$doc])*
        #[repr(C)]
        struct $name {
            _data: [u8; 0],
            _marker: PhantomData<(*mut u8, PhantomPinned)>,
        }
    };
}

opaque_c_type!(
    /// `ps_decoder_t`.
    PsDecoder
);
opaque_c_type!(
    /// `cmd_ln_t`, a parsed configuration.
    CmdLn
);
opaque_c_type!(
    /// `arg_t`, the definition of one configuration argument.
    ArgDefinition
);
opaque_c_type!(
    /// `logmath_t`, the decoder's integer log base.
    LogMath
);
opaque_c_type!(
    /// `ps_seg_t`, an iterator over the words of a hypothesis.
    PsSeg
);
opaque_c_type!(
    /// `ngram_model_t`, an n-gram language model.
    NgramModel
);

// Signatures copied from pocketsphinx.h, ps_search.h, cmd_ln.h, logmath.h and
// err.h of 0.8+5prealpha: `int32` is `int`, `int16` is `short`, `uint8` is
// `unsigned char`, `float64` is `double`.
extern "C" {
    fn ps_args() -> *const ArgDefinition;
    fn cmd_ln_parse_r(
        inout_cmdln: *mut CmdLn,
        definitions: *const ArgDefinition,
        argc: c_int,
        argv: *mut *mut c_char,
        strict: c_int,
    ) -> *mut CmdLn;
    fn cmd_ln_free_r(cmdln: *mut CmdLn) -> c_int;
    fn err_set_logfp(stream: *mut c_void);

    fn ps_init(config: *mut CmdLn) -> *mut PsDecoder;
    fn ps_free(ps: *mut PsDecoder) -> c_int;
    fn ps_get_logmath(ps: *mut PsDecoder) -> *mut LogMath;
    fn ps_set_jsgf_string(
        ps: *mut PsDecoder,
        name: *const c_char,
        jsgf_string: *const c_char,
    ) -> c_int;
    fn ps_set_search(ps: *mut PsDecoder, name: *const c_char) -> c_int;
    fn ps_set_lm_file(ps: *mut PsDecoder, name: *const c_char, path: *const c_char) -> c_int;
    fn ps_get_prob(ps: *mut PsDecoder) -> i32;

    fn ps_start_utt(ps: *mut PsDecoder) -> c_int;
    fn ps_process_raw(
        ps: *mut PsDecoder,
        data: *const i16,
        n_samples: usize,
        no_search: c_int,
        full_utt: c_int,
    ) -> c_int;
    fn ps_get_in_speech(ps: *mut PsDecoder) -> u8;
    fn ps_end_utt(ps: *mut PsDecoder) -> c_int;
    fn ps_get_hyp(ps: *mut PsDecoder, out_best_score: *mut i32) -> *const c_char;

    fn ps_seg_iter(ps: *mut PsDecoder) -> *mut PsSeg;
    fn ps_seg_next(seg: *mut PsSeg) -> *mut PsSeg;
    fn ps_seg_word(seg: *mut PsSeg) -> *const c_char;
    fn ps_seg_frames(seg: *mut PsSeg, out_start_frame: *mut c_int, out_end_frame: *mut c_int);
    fn ps_seg_prob(
        seg: *mut PsSeg,
        out_acoustic_score: *mut i32,
        out_language_score: *mut i32,
        out_language_backoff: *mut i32,
    ) -> i32;

    fn logmath_exp(lmath: *mut LogMath, logb_p: c_int) -> f64;
    fn logmath_init(base: f64, shift: c_int, use_table: c_int) -> *mut LogMath;

    // ngram_model.h. `file_type` 0 is NGRAM_AUTO.
    fn ngram_model_read(
        config: *mut CmdLn,
        file_name: *const c_char,
        file_type: c_int,
        lmath: *mut LogMath,
    ) -> *mut NgramModel;
    fn ngram_model_free(model: *mut NgramModel) -> c_int;
    fn ngram_model_get_counts(model: *mut NgramModel) -> *const u32;
    fn ngram_word(model: *mut NgramModel, wid: i32) -> *const c_char;
    fn ngram_ng_score(
        model: *mut NgramModel,
        wid: i32,
        history: *mut i32,
        n_hist: i32,
        n_used: *mut i32,
    ) -> i32;
}

/// The words of the language model at `path` (any format PocketSphinx
/// reads), each with its unigram log probability in the model's integer log
/// base (higher is more frequent), in the model's order. The engine ranks
/// them to choose the dictation decoder's vocabulary.
pub(super) fn unigram_scores(path: &str) -> Result<Vec<(String, i32)>, String> {
    silence_logging();
    let path_c = c_string(path, "the language model path")?;
    // The base PocketSphinx's decoder uses (-logbase 1.0001); only the order
    // of the scores is used, so any base would do.
    // SAFETY: plain constructor; the model takes ownership of it below (the
    // header says so: it must not be freed separately).
    let logmath = unsafe { logmath_init(1.0001, 0, 0) };
    if logmath.is_null() {
        return Err("cannot set up PocketSphinx's log arithmetic".into());
    }
    // SAFETY: a null configuration is accepted (the weights then stay at
    // their defaults); the path is a valid C string for the call; `logmath`
    // is owned by the model from here on (on failure its few bytes are left:
    // the engine then fails to load).
    let model = unsafe { ngram_model_read(ptr::null_mut(), path_c.as_ptr(), 0, logmath) };
    if model.is_null() {
        return Err(format!(
            "PocketSphinx cannot read the language model {path}"
        ));
    }
    // SAFETY: `model` is non-null and ours until `ngram_model_free` below;
    // the counts array lives as long as the model, and its first entry is the
    // number of unigrams, whose ids run from 0.
    let words = unsafe {
        let n_unigrams = *ngram_model_get_counts(model);
        let mut words = Vec::with_capacity(n_unigrams as usize);
        for wid in 0..n_unigrams as i32 {
            let mut n_used: i32 = 0;
            let score = ngram_ng_score(model, wid, ptr::null_mut(), 0, &mut n_used);
            if let Some(word) = copy_c_string(ngram_word(model, wid)) {
                words.push((word, score));
            }
        }
        ngram_model_free(model);
        words
    };
    Ok(words)
}

/// The search name the grammar is registered under.
const GRAMMAR_SEARCH_NAME: &CStr = c"teachbot";

/// The search name the general language model is registered under.
const LANGUAGE_MODEL_SEARCH_NAME: &CStr = c"dictation";

/// One word of a hypothesis, as PocketSphinx reports it.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Segment {
    /// The dictionary entry, e.g. `left`, `don't(2)`, `<sil>`, `[NOISE]`.
    pub word: String,
    /// First frame, inclusive. 5prealpha counts frames from the start of the
    /// stream, across utterances and dropped silence included.
    pub start_frame: i32,
    /// Last frame, inclusive.
    pub end_frame: i32,
    /// Posterior probability in [0, 1]; 1 when the decoder computed none
    /// (its log posterior is then 0).
    pub posterior: f64,
    /// The acoustic score of the word's frames (log, the decoder's base;
    /// higher is better).
    pub acoustic_score: i32,
}

/// What a decoder is configured with, as PocketSphinx's command-line
/// arguments take it (strings). The paths must name an existing folder and
/// file: the caller checks, since PocketSphinx only logs what is missing.
pub(super) struct DecoderSettings<'a> {
    /// The acoustic model folder (`-hmm`).
    pub acoustic_model_dir: &'a str,
    /// The pronunciation dictionary (`-dict`).
    pub dictionary: &'a str,
    /// Further arguments, name and value (`("-beam", "1e-80")`); any not
    /// given keep PocketSphinx's defaults.
    pub arguments: &'a [(&'a str, &'a str)],
}

/// One PocketSphinx decoder and its configuration, owned by one stream.
pub(super) struct Decoder {
    decoder: NonNull<PsDecoder>,
    config: NonNull<CmdLn>,
}

// SAFETY: a `ps_decoder_t` (and the `cmd_ln_t` it retains) may be used from any
// thread, just not from two at once: it holds no thread-local state; the
// process-wide state PocketSphinx touches is the log file, set once before any
// decoder exists by `silence_logging`, and the front end's warping statics,
// written only while `CONSTRUCTION` is held. `Decoder` owns both pointers
// exclusively (it is not `Clone`, never hands them out, and every method that
// uses them takes `&mut self` or `&self` on a type that is not `Sync`), so
// moving it to another thread moves the only handle.
unsafe impl Send for Decoder {}

/// Turns PocketSphinx's logging off for the whole process, once.
///
/// Why not `-logfn /dev/null`: sphinxbase's `err_set_logfile` (what `-logfn`
/// calls on every `ps_init`) closes the previous log file, so one stream
/// starting while another is logging could write to a closed `FILE`.
/// `err_set_logfp(NULL)` only sets a flag, and it runs before any decoder exists.
fn silence_logging() {
    static SILENCED: Once = Once::new();
    SILENCED.call_once(|| {
        // SAFETY: a null stream is documented (err.h) to disable logging; this
        // runs once, before this module creates any configuration or decoder,
        // so no PocketSphinx call is logging concurrently.
        unsafe { err_set_logfp(ptr::null_mut()) }
    });
}

/// Held while a decoder is created or given its grammar. sphinxbase's front
/// end keeps its frequency-warping parameters in file-level statics
/// (`fe_warp_*.c`) that every `ps_init` writes; two streams starting at once
/// would write them concurrently. Decoding itself touches no shared state and
/// runs unlocked. The lock guards no data, so a poisoned one is still good.
static CONSTRUCTION: Mutex<()> = Mutex::new(());

/// `text` as a C string, or an error naming `what` if it holds a NUL byte.
fn c_string(text: &str, what: &str) -> Result<CString, String> {
    CString::new(text).map_err(|_| format!("{what} contains a NUL byte"))
}

/// Copies a string PocketSphinx owns; `None` for a null pointer.
///
/// # Safety
/// `text` must be null or point to a NUL-terminated string that stays valid
/// for the duration of the call.
unsafe fn copy_c_string(text: *const c_char) -> Option<String> {
    if text.is_null() {
        return None;
    }
    // SAFETY: non-null, and the caller guarantees it is NUL-terminated and valid.
    let text = unsafe { CStr::from_ptr(text) };
    Some(text.to_string_lossy().into_owned())
}

impl Decoder {
    /// Loads the acoustic model and dictionary. The decoder has no search
    /// until [`Decoder::set_grammar`]. Errors are PocketSphinx's refusals, in words.
    pub(super) fn new(settings: &DecoderSettings<'_>) -> Result<Decoder, String> {
        silence_logging();
        // An argument vector as a command line has it: the program's name
        // first (cmd_ln_parse_r skips it), then name-value pairs.
        let mut argument_texts: Vec<CString> = vec![c"teachbot".to_owned()];
        argument_texts.push(c"-hmm".to_owned());
        argument_texts.push(c_string(
            settings.acoustic_model_dir,
            "the acoustic model path",
        )?);
        argument_texts.push(c"-dict".to_owned());
        argument_texts.push(c_string(settings.dictionary, "the dictionary path")?);
        for (name, value) in settings.arguments {
            argument_texts.push(c_string(name, "an argument name")?);
            argument_texts.push(c_string(value, name)?);
        }
        let mut argument_pointers: Vec<*mut c_char> = argument_texts
            .iter()
            .map(|text| text.as_ptr().cast_mut())
            .collect();
        let argument_count = c_int::try_from(argument_pointers.len())
            .map_err(|_| "too many decoder arguments".to_owned())?;
        let _construction = CONSTRUCTION.lock().unwrap_or_else(PoisonError::into_inner);

        // SAFETY: `ps_args()` returns a static table of argument definitions;
        // `argument_pointers` holds `argument_count` pointers to NUL-terminated
        // strings owned by `argument_texts`, which outlives the call;
        // cmd_ln_parse_r only reads them (it copies the values it keeps), the
        // `*mut` being the C signature's, not a write.
        let config = unsafe {
            cmd_ln_parse_r(
                ptr::null_mut(),
                ps_args(),
                argument_count,
                argument_pointers.as_mut_ptr(),
                1,
            )
        };
        let config = NonNull::new(config)
            .ok_or_else(|| "the configuration was refused (cmd_ln_parse_r failed)".to_owned())?;

        // SAFETY: `config` is a valid configuration just created; ps_init
        // takes its own reference, so ours stays ours to free.
        let decoder = unsafe { ps_init(config.as_ptr()) };
        let Some(decoder) = NonNull::new(decoder) else {
            // SAFETY: `config` is valid and no decoder holds it.
            unsafe { cmd_ln_free_r(config.as_ptr()) };
            return Err(
                "the acoustic model or dictionary could not be loaded (ps_init failed)".to_owned(),
            );
        };
        Ok(Decoder { decoder, config })
    }

    /// Registers `jsgf` (JSGF text) and makes it the active search. Every
    /// word must be in the dictionary.
    pub(super) fn set_grammar(&mut self, jsgf: &str) -> Result<(), String> {
        let jsgf = c_string(jsgf, "the grammar")?;
        let _construction = CONSTRUCTION.lock().unwrap_or_else(PoisonError::into_inner);
        // SAFETY: the decoder is valid and owned by `self`; both strings are
        // NUL-terminated and outlive the call (PocketSphinx parses the grammar
        // and copies the name).
        let status = unsafe {
            ps_set_jsgf_string(
                self.decoder.as_ptr(),
                GRAMMAR_SEARCH_NAME.as_ptr(),
                jsgf.as_ptr(),
            )
        };
        if status < 0 {
            return Err(
                "the JSGF grammar was refused (a syntax error, or a word missing from the dictionary)"
                    .to_owned(),
            );
        }
        // SAFETY: as above; the search of that name was just registered.
        let status = unsafe { ps_set_search(self.decoder.as_ptr(), GRAMMAR_SEARCH_NAME.as_ptr()) };
        if status < 0 {
            return Err(
                "the grammar search could not be activated (ps_set_search failed)".to_owned(),
            );
        }
        Ok(())
    }

    /// Loads the n-gram language model at `path` (ARPA or binary) and makes
    /// it the active search: free speech, every word of the dictionary.
    pub(super) fn set_language_model(&mut self, path: &str) -> Result<(), String> {
        let path = c_string(path, "the language model path")?;
        let _construction = CONSTRUCTION.lock().unwrap_or_else(PoisonError::into_inner);
        // SAFETY: the decoder is valid and owned by `self`; both strings are
        // NUL-terminated and outlive the call (PocketSphinx reads the file
        // and copies the name).
        let status = unsafe {
            ps_set_lm_file(
                self.decoder.as_ptr(),
                LANGUAGE_MODEL_SEARCH_NAME.as_ptr(),
                path.as_ptr(),
            )
        };
        if status < 0 {
            return Err("the language model was refused (ps_set_lm_file failed)".to_owned());
        }
        // SAFETY: as above; the search of that name was just registered.
        let status =
            unsafe { ps_set_search(self.decoder.as_ptr(), LANGUAGE_MODEL_SEARCH_NAME.as_ptr()) };
        if status < 0 {
            return Err(
                "the language model search could not be activated (ps_set_search failed)"
                    .to_owned(),
            );
        }
        Ok(())
    }

    /// Computes word posteriors over the last utterance's lattice, so that
    /// [`Decoder::segments`] reports them (only a language model search
    /// builds a lattice here; a grammar search keeps posteriors of 1).
    pub(super) fn compute_posteriors(&mut self) {
        // SAFETY: the decoder is valid and owned by `self`; the call only
        // reads the finished utterance's lattice and stores posteriors in it.
        unsafe {
            ps_get_prob(self.decoder.as_ptr());
        }
    }

    /// Starts an utterance (`ps_start_utt`).
    pub(super) fn start_utterance(&mut self) -> Result<(), String> {
        // SAFETY: the decoder is valid and owned by `self`.
        let status = unsafe { ps_start_utt(self.decoder.as_ptr()) };
        if status < 0 {
            return Err("ps_start_utt failed".to_owned());
        }
        Ok(())
    }

    /// Feeds 16 kHz mono samples to the running utterance (`ps_process_raw`,
    /// in live mode: not a whole utterance, search as it goes).
    pub(super) fn process(&mut self, samples: &[i16]) -> Result<(), String> {
        if samples.is_empty() {
            return Ok(());
        }
        // SAFETY: the decoder is valid and owned by `self`; `samples` is a
        // live slice of exactly `samples.len()` int16 values, only read.
        let n_frames =
            unsafe { ps_process_raw(self.decoder.as_ptr(), samples.as_ptr(), samples.len(), 0, 0) };
        if n_frames < 0 {
            return Err("ps_process_raw failed (was the utterance started?)".to_owned());
        }
        Ok(())
    }

    /// Whether the voice activity detector hears speech in the last frames
    /// fed (it keeps saying so for `-vad_postspeech` frames after speech ends).
    pub(super) fn in_speech(&mut self) -> bool {
        // SAFETY: the decoder is valid and owned by `self`.
        unsafe { ps_get_in_speech(self.decoder.as_ptr()) != 0 }
    }

    /// Ends the running utterance (`ps_end_utt`): the hypothesis becomes final.
    pub(super) fn end_utterance(&mut self) -> Result<(), String> {
        // SAFETY: the decoder is valid and owned by `self`.
        let status = unsafe { ps_end_utt(self.decoder.as_ptr()) };
        if status < 0 {
            return Err("ps_end_utt failed".to_owned());
        }
        Ok(())
    }

    /// The best hypothesis so far, or the final one after
    /// [`Decoder::end_utterance`]. `None` when there is none; in particular a
    /// final `None` means no path reached the grammar's end.
    pub(super) fn hypothesis(&mut self) -> Option<String> {
        self.scored_hypothesis().map(|(text, _)| text)
    }

    /// The best hypothesis and its path score (in the decoder's integer log
    /// base, higher is better), as [`Decoder::hypothesis`].
    pub(super) fn scored_hypothesis(&mut self) -> Option<(String, i32)> {
        let mut best_score: i32 = 0;
        // SAFETY: the decoder is valid and owned by `self`; the score pointer
        // is a live local. The returned string belongs to the decoder and is
        // valid until its next call, and is copied before that.
        unsafe {
            let text = ps_get_hyp(self.decoder.as_ptr(), &mut best_score);
            copy_c_string(text).map(|text| (text, best_score))
        }
    }

    /// The words of the best hypothesis with their frames and posteriors,
    /// fillers and silences included.
    pub(super) fn segments(&mut self) -> Vec<Segment> {
        let mut segments = Vec::new();
        // SAFETY: the decoder is valid and owned by `self`.
        let logmath = unsafe { ps_get_logmath(self.decoder.as_ptr()) };
        // SAFETY: as above; the iterator is null when there is no hypothesis.
        let mut seg = unsafe { ps_seg_iter(self.decoder.as_ptr()) };
        while !seg.is_null() {
            let (mut start_frame, mut end_frame): (c_int, c_int) = (0, 0);
            let (mut acoustic, mut language, mut backoff): (i32, i32, i32) = (0, 0, 0);
            // SAFETY: `seg` is a live iterator of this decoder (non-null, not
            // yet advanced past the end); the out-pointers are live locals;
            // the word string is valid until `ps_seg_next` and is copied first.
            let (word, log_posterior) = unsafe {
                ps_seg_frames(seg, &mut start_frame, &mut end_frame);
                let log_posterior = ps_seg_prob(seg, &mut acoustic, &mut language, &mut backoff);
                (copy_c_string(ps_seg_word(seg)), log_posterior)
            };
            let posterior = if log_posterior == 0 || logmath.is_null() {
                1.0
            } else {
                // SAFETY: `logmath` is the decoder's own, non-null, valid while
                // the decoder is.
                unsafe { logmath_exp(logmath, log_posterior) }.clamp(0.0, 1.0)
            };
            if let Some(word) = word {
                segments.push(Segment {
                    word,
                    start_frame,
                    end_frame,
                    posterior,
                    acoustic_score: acoustic,
                });
            }
            // SAFETY: `seg` is live; ps_seg_next frees it and returns the next
            // one, or null (having freed everything) at the end.
            seg = unsafe { ps_seg_next(seg) };
        }
        segments
    }
}

impl Drop for Decoder {
    fn drop(&mut self) {
        // SAFETY: both pointers are valid and owned only by `self`, which is
        // being dropped, so neither is used again. The decoder goes first: it
        // holds its own reference to the configuration.
        unsafe {
            ps_free(self.decoder.as_ptr());
            cmd_ln_free_r(self.config.as_ptr());
        }
    }
}
