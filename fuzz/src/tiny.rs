//! The tiny architecture of the fuzz targets' models: the reference network with every width
//! cut to a few units, so one execution costs microseconds, not milliseconds.

use mfp_core::ModelConfig;

/// The reference config with `modes` modes, `hist` / `fut` steps and tiny widths.
pub fn config(modes: usize, hist: usize, fut: usize) -> ModelConfig {
    let mut c = ModelConfig::reference(modes);
    (c.hist_steps, c.fut_steps) = (hist, fut);
    (c.encoder_size, c.decoder_size, c.input_embedding_size) = (4, 4, 2);
    (
        c.dyn_embedding_size,
        c.nbr_atten_embedding_size,
        c.dec_nbr_enc_size,
    ) = (2, 3, 2);
    c
}
