# One real camera, shown live and recorded: the newest frame is written to a PNG that an image
# viewer reloads (feh --reload 0.2 recording/camera_view/preview.png), and every frame goes to
# recording/camera_view/ (left/NNNNNN.png and frames.csv with the capture stamps; replay it
# with io.playback, output `image`). The camera is the first V4L2 device; give
# another device, a video file or an image sequence with --set (README: "Real cameras"):
#   build/bin/rhecs run pipelines/camera_view.yaml --set stages.camera.params.uri=/dev/video2
#   build/bin/rhecs run pipelines/camera_view.yaml \
#     --set 'stages.camera.params.uri="/usr/share/visp-images-data/ViSP-images/mire-2/image.%04d.pgm"'
# The source clock: the camera paces the run (a file at the pace of its time stamps).
name: camera_view
stages:
  camera:  { type: camera.capture, params: { uri: /dev/video0, mode: grey } }
  preview: { type: io.preview, in: { image: camera.image }, params: { file: recording/camera_view/preview.png, rate_hz: 5 } }
  record:  { type: io.stereo_recorder, in: { image: camera.image }, params: { directory: recording/camera_view } }
run: { frames: 0, clock: source }
