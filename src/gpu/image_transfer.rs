//! Uploads and readbacks of images, as steps through the recorder: the
//! barriers before and after each copy come from the image's state the
//! recorder keeps, as for every pass, and the state they leave is the one it
//! keeps after (no second copy of an image's state anywhere).

use super::recorder::{ImageUse, Recorder, Step};
use super::{Access, Image};
use anyhow::Result;

impl Recorder {
    /// Fills every layer of `image` with `data` (tightly packed, layer after
    /// layer) and leaves it in `next`; waits for the copy.
    pub fn upload(&mut self, image: &Image, data: &[u8], next: Access) -> Result<()> {
        let staging = image.upload_staging(data)?;
        let dst = ImageUse::new(image, Access::TransferWrite);
        self.submit_and_wait(vec![
            Step::new(None, vec![dst], |cmd| {
                image.record_copy_from(cmd, &staging, dst.layout());
                Ok(())
            }),
            Step::transition(vec![ImageUse::new(image, next)]),
        ])
    }

    /// Every layer of `image`, tightly packed, layer after layer. Waits for
    /// the work submitted before; the image stays in `TransferRead` until a
    /// step declares another use.
    pub fn readback(&mut self, image: &Image) -> Result<Vec<u8>> {
        self.readback_layers(image, 0, image.desc.layers)
    }

    /// Layer `layer` of `image`, tightly packed.
    pub fn readback_layer(&mut self, image: &Image, layer: u32) -> Result<Vec<u8>> {
        self.readback_layers(image, layer, 1)
    }

    fn readback_layers(&mut self, image: &Image, first: u32, count: u32) -> Result<Vec<u8>> {
        let staging = image.readback_staging(first, count)?;
        // The whole image changes layout: the recorder keeps one state per image.
        let src = ImageUse::new(image, Access::TransferRead);
        self.submit_and_wait(vec![Step::new(None, vec![src], |cmd| {
            image.record_copy_to(cmd, &staging, (first, count), src.layout());
            Ok(())
        })])?;
        staging.read()
    }
}
