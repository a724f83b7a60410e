//! T4 placeholder until the statistics tier lands.
use anyhow::Result;
pub fn t4(
    _rows: &mut Vec<crate::validate::Row>,
    _py: &std::path::Path,
    _work: &std::path::Path,
    _quick: bool,
) -> Result<()> {
    anyhow::bail!("T4 is not implemented yet")
}
