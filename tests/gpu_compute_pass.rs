#[path = "common/mod.rs"]
mod common;

#[test]
fn compute_pass() -> anyhow::Result<()> {
    let (counter, device) = common::setup(false)?;
    common::run_compute(&device)?;
    drop(device);
    common::assert_no_validation_errors(&counter);
    Ok(())
}

#[test]
fn buffer_staging_roundtrip() -> anyhow::Result<()> {
    let (counter, device) = common::setup(false)?;
    common::run_buffer_roundtrip(&device)?;
    drop(device);
    common::assert_no_validation_errors(&counter);
    Ok(())
}
