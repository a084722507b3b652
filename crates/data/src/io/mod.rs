//! Readers and writers: every format loads into the one [`crate::Dataset`] model.
//!
//! (Filled in by the I/O work: CSV/gzip, UEA `.ts`, Parquet.)
