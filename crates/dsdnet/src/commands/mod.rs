pub mod dmp;
mod dmp_demo;
pub mod generate;
