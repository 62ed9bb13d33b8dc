#[path = "common/mod.rs"]
mod common;

#[test]
fn multiview_layers() -> anyhow::Result<()> {
    let (counter, device) = common::setup(false)?;
    common::run_multiview(&device)?;
    drop(device);
    common::assert_no_validation_errors(&counter);
    Ok(())
}
