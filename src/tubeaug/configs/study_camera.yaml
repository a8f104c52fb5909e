# The camera study (issue 27): one demonstration per seed flown through the vehicle's real
# camera (configs/cameras/downward_wide.yaml: 320 x 240 behind a wide distorting lens,
# vignetting, auto-exposure, noise, 30 ms latency) in the room lit by lamps and a window; each
# seed's room reconstructed from its demonstration's own undistorted frames; VSA-100+BC trained
# as the quick main job (16 epochs, cosine rate, random cameras, tube samples in 1.5 x the
# tube's box, unseen pixels filled), evaluated through the same camera in the true room on the
# validation seed block. The conditions are the candidate designs: the tube samples as ideal
# pinhole renders of the reconstruction (today's design, `tube_images.camera: pinhole`), those
# with the calibrated camera's look laid on (`run.camera_look`: its vignetting, an exposure
# error, its noise, the latency as a shift along the velocity), seen through the vehicle's own
# camera model on the reconstruction (`camera: vehicle`, the default), and that with one more
# remedy each: smooth random gain fields across training images
# (`run.train.photometric.regions`), local contrast normalisation at the network's input
# (`run.policy.image_norm: local`), the expert's own labels for the tube samples
# (`run.tube_label: expert`).
preset: camera
out: runs/study-camera
method: vsa-100+bc
seeds: [0, 1]
workers: 2
camera_model: {file: downward_wide}
world: {lighting: lamps_and_window}
run:
  rounds: 1
  demos_per_round: 1
  eval_episodes: 20
  min_train_samples: 30000
  tube_scale: 1.5
  fill_unseen: true
  train: {epochs: 16, lr_schedule: cosine, batch_size: 32, lr: 0.001, threads: 1,
          precision: fp32, photometric: {p: 0.8}}
conditions:
  - {name: pinhole renders, family: camera, series: current,
     tube_images: {kind: reconstruction, camera: pinhole}}
  - {name: pinhole + camera look, family: camera, series: candidate,
     tube_images: {kind: reconstruction, camera: pinhole}, overrides: {run.camera_look: {}}}
  - {name: vehicle camera, family: camera, series: candidate,
     tube_images: {kind: reconstruction}}
  - {name: vehicle camera + light fields, family: camera, series: candidate,
     tube_images: {kind: reconstruction}, overrides: {run.train.photometric.regions: {}}}
  - {name: vehicle camera + local contrast, family: camera, series: candidate,
     tube_images: {kind: reconstruction}, overrides: {run.policy.image_norm: local}}
  - {name: vehicle camera + expert labels, family: camera, series: candidate,
     tube_images: {kind: reconstruction}, overrides: {run.tube_label: expert}}
  # an imperfect augmentation world: the true room with its texture blurred by 8 cm (a real
  # photogrammetry mesh is blurrier than ours), through the chosen design
  - {name: "pinhole + camera look, texture blur 8 cm", family: "texture blur [m]", level: 0.08,
     series: chosen, tube_images: {kind: degraded, degrade: {blur_m: 0.08}, camera: pinhole},
     overrides: {run.camera_look: {}}}
  # a remedy for the blurred texture: training cameras that also sharpen (an unsharp mask of up
  # to 1.5 on the jittered images not blurred)
  - {name: "pinhole + camera look + sharpening, texture blur 8 cm", family: "texture blur [m]",
     level: 0.08, series: remedy,
     tube_images: {kind: degraded, degrade: {blur_m: 0.08}, camera: pinhole},
     overrides: {run.camera_look: {}, run.train.photometric.sharpen: 1.5}}
  # for light that changes across the room at deployment (a lamp off, a shadow): the chosen
  # design with smooth random gain fields across the training images
  - {name: pinhole + camera look + light fields, family: camera, series: candidate,
     tube_images: {kind: reconstruction, camera: pinhole},
     overrides: {run.camera_look: {}, run.train.photometric.regions: {}}}
  # after the envelope (docs/results/camera/): the look drawn wider around the calibrated camera
  # (vignetting 0.5-3x the file's strength, exposure errors of +-1 stop) with light fields
  - {name: pinhole + wide camera look + light fields, family: camera, series: candidate,
     tube_images: {kind: reconstruction, camera: pinhole},
     overrides: {run.camera_look: {exposure_stops: 1.0, vignetting_scale: [0.5, 3.0]},
                 run.train.photometric.regions: {}}}
  # stronger light fields (factors 0.5-2 on a 4 x 4 grid) for the lamp-off and shadow cells
  - {name: pinhole + camera look + strong light fields, family: camera, series: candidate,
     tube_images: {kind: reconstruction, camera: pinhole},
     overrides: {run.camera_look: {}, run.train.photometric.regions: {gain: [0.5, 2.0],
                                                                      cells: 4}}}
  # an input that no smooth light field changes (the log image less its local mean, a
  # single-scale retinex, sigma 4 px: image_norm log_local), for the lamp-off, shadow,
  # vignetting and exposure cells of the envelope
  - {name: pinhole + camera look + retinex input, family: camera, series: candidate,
     tube_images: {kind: reconstruction, camera: pinhole},
     overrides: {run.camera_look: {}, run.policy.image_norm: log_local,
                 run.policy.local_norm_px: 4.0}}
  - {name: pinhole + camera look + retinex input + strong light fields, family: camera,
     series: candidate, tube_images: {kind: reconstruction, camera: pinhole},
     overrides: {run.camera_look: {}, run.policy.image_norm: log_local,
                 run.policy.local_norm_px: 4.0,
                 run.train.photometric.regions: {gain: [0.5, 2.0], cells: 4}}}
  # strong light fields plus the shapes real light has: a hard-edged shadow on half of the
  # images, two pools of light that come or go, another lens fall-off (photometric.patches)
  - {name: pinhole + camera look + strong light fields + light patches, family: camera,
     series: candidate, tube_images: {kind: reconstruction, camera: pinhole},
     overrides: {run.camera_look: {}, run.train.photometric.regions: {gain: [0.5, 2.0],
                                                                      cells: 4},
                 run.train.photometric.patches: {}}}
  # for gusts at W's bound (0.25 m g: 55 / 47 % of the validation episodes): tube samples
  # in twice the tube's section instead of 1.5 times
  - {name: pinhole + camera look + tube x2, family: camera, series: candidate,
     tube_images: {kind: reconstruction, camera: pinhole},
     overrides: {run.camera_look: {}, run.tube_scale: 2.0}}
  # is it the training budget? The light variety that cost precision at 16 epochs (strong
  # light fields + light patches), with the tube samples in 2x the tube's section, trained
  # three times as long (48 epochs, the same 30,000 samples and cosine rate)
  - {name: pinhole + camera look + tube x2 + strong light fields + light patches + 48 epochs,
     family: camera, series: candidate, tube_images: {kind: reconstruction, camera: pinhole},
     overrides: {run.camera_look: {}, run.tube_scale: 2.0, run.train.epochs: 48,
                 run.train.photometric.regions: {gain: [0.5, 2.0], cells: 4},
                 run.train.photometric.patches: {}}}
  # and the training length alone: the chosen design with the 2x tube at 48 epochs, no light
  # variety (what the epochs give without the invariance the light variety asks for)
  - {name: pinhole + camera look + tube x2 + 48 epochs, family: camera, series: candidate,
     tube_images: {kind: reconstruction, camera: pinhole},
     overrides: {run.camera_look: {}, run.tube_scale: 2.0, run.train.epochs: 48}}
  # the texture blurred by 8 cm with a fixed input low-pass of 3 px in the policy's graph
  # (applied in training and deployment alike: the true room's sharp images and the blurred
  # tube samples then reach the network about equally blurred, 3.0 against 3.3 px; 2 px gave
  # 37.5 % in the reconstruction study, docs/results/texture-blur-diagnosis/), and what the
  # low-pass costs on the chosen design's own reconstruction
  - {name: "pinhole + camera look + input low-pass 3 px, texture blur 8 cm",
     family: "texture blur [m]", level: 0.08, series: remedy,
     tube_images: {kind: degraded, degrade: {blur_m: 0.08}, camera: pinhole},
     overrides: {run.camera_look: {}, run.policy.input_blur_px: 3.0}}
  - {name: pinhole + camera look + input low-pass 3 px, family: camera, series: candidate,
     tube_images: {kind: reconstruction, camera: pinhole},
     overrides: {run.camera_look: {}, run.policy.input_blur_px: 3.0}}
  # the light variety with the 2x tube at twice that length again (96 epochs): at 48 it held
  # the half-room-darker cells but lost gusts and exposure, where the 2x tube alone at 48
  # epochs held gusts and exposure: is the light variety's loss of precision a matter of
  # training length?
  - {name: pinhole + camera look + tube x2 + strong light fields + light patches + 96 epochs,
     family: camera, series: candidate, tube_images: {kind: reconstruction, camera: pinhole},
     overrides: {run.camera_look: {}, run.tube_scale: 2.0, run.train.epochs: 96,
                 run.train.photometric.regions: {gain: [0.5, 2.0], cells: 4},
                 run.train.photometric.patches: {}}}
  # the two best single changes together: the 2x tube at 48 epochs with the 3 px input
  # low-pass, on the reconstruction and on the texture blurred by 8 cm
  - {name: pinhole + camera look + tube x2 + 48 epochs + input low-pass 3 px, family: camera,
     series: candidate, tube_images: {kind: reconstruction, camera: pinhole},
     overrides: {run.camera_look: {}, run.tube_scale: 2.0, run.train.epochs: 48,
                 run.policy.input_blur_px: 3.0}}
  - {name: "pinhole + camera look + tube x2 + 48 epochs + input low-pass 3 px, texture blur 8 cm",
     family: "texture blur [m]", level: 0.08, series: remedy,
     tube_images: {kind: degraded, degrade: {blur_m: 0.08}, camera: pinhole},
     overrides: {run.camera_look: {}, run.tube_scale: 2.0, run.train.epochs: 48,
                 run.policy.input_blur_px: 3.0}}
  # the gust design (2x the tube, 48 epochs, the 3 px low-pass) with the light variety that
  # held the half-room-darker cells: does the low-pass keep the precision the light variety
  # cost? And the same with a wider network (12-24-24 channels: 1.7x the multiply-adds), in
  # case what the light variety costs is capacity; and, instead of learning the invariance, an
  # input without the room's large-scale light: the retinex at sigma 12 px (4 px removed the
  # position cues as well, 72.5 %)
  - {name: pinhole + camera look + tube x2 + 48 epochs + input low-pass 3 px + light variety,
     family: camera, series: candidate, tube_images: {kind: reconstruction, camera: pinhole},
     overrides: {run.camera_look: {}, run.tube_scale: 2.0, run.train.epochs: 48,
                 run.policy.input_blur_px: 3.0,
                 run.train.photometric.regions: {gain: [0.5, 2.0], cells: 4},
                 run.train.photometric.patches: {}}}
  - {name: "pinhole + camera look + tube x2 + 48 epochs + input low-pass 3 px + light variety, 12-24-24 network",
     family: camera, series: candidate, tube_images: {kind: reconstruction, camera: pinhole},
     overrides: {run.camera_look: {}, run.tube_scale: 2.0, run.train.epochs: 48,
                 run.policy.input_blur_px: 3.0, run.policy.conv_channels: [12, 24, 24, 8],
                 run.train.photometric.regions: {gain: [0.5, 2.0], cells: 4},
                 run.train.photometric.patches: {}}}
  # the shadow of a quarter of the room (shadow_over level 1) cuts the two lamp pools at x =
  # -3 m with a hard edge across the policy's view: 0.27-0.39 of the lit floor's brightness
  # behind it (measured through the camera), at the dark end of the light patches' shadows
  # (0.3-0.9, on half of the jittered images); every light variety lost that cell (5-45 %).
  # The same light variety with shadows drawn down to 0.15, on 70 % of the jittered images
  - {name: pinhole + camera look + tube x2 + 48 epochs + input low-pass 3 px + light variety with deep shadows,
     family: camera, series: candidate, tube_images: {kind: reconstruction, camera: pinhole},
     overrides: {run.camera_look: {}, run.tube_scale: 2.0, run.train.epochs: 48,
                 run.policy.input_blur_px: 3.0,
                 run.train.photometric.regions: {gain: [0.5, 2.0], cells: 4},
                 run.train.photometric.patches: {shadow: [0.15, 0.9], p_shadow: 0.7}}}
  # a band-pass input instead of the light variety: the 3 px low-pass removes the fine texture
  # in which the reconstruction's renders differ from the camera's frames, the retinex at 12 px
  # the large-scale light a lamp switched off or a shadow changes; what is left (texture at
  # 3-12 px) is what both the reconstruction and every lighting of the room keep
  - {name: pinhole + camera look + tube x2 + 48 epochs + input low-pass 3 px + retinex 12 px,
     family: camera, series: candidate, tube_images: {kind: reconstruction, camera: pinhole},
     overrides: {run.camera_look: {}, run.tube_scale: 2.0, run.train.epochs: 48,
                 run.policy.input_blur_px: 3.0, run.policy.image_norm: log_local,
                 run.policy.local_norm_px: 12.0}}
  # the light variety takes the lamps' pools from the policy's cues, and with them part of its
  # precision far from the reference (gusts at W's bound: 47.5 / 42.5 % with the 2x tube):
  # tube samples out to 3x the tube's section, for a policy that must recover from farther
  - {name: pinhole + camera look + tube x3 + 48 epochs + input low-pass 3 px + light variety,
     family: camera, series: candidate, tube_images: {kind: reconstruction, camera: pinhole},
     overrides: {run.camera_look: {}, run.tube_scale: 3.0, run.train.epochs: 48,
                 run.policy.input_blur_px: 3.0,
                 run.train.photometric.regions: {gain: [0.5, 2.0], cells: 4},
                 run.train.photometric.patches: {}}}
  # the band-pass input with the light variety: what the retinex leaves of a shadow is its
  # edge, which the light patches draw (the smooth fields it removes anyway)
  - {name: pinhole + camera look + tube x2 + 48 epochs + input low-pass 3 px + retinex 12 px + light variety,
     family: camera, series: candidate, tube_images: {kind: reconstruction, camera: pinhole},
     overrides: {run.camera_look: {}, run.tube_scale: 2.0, run.train.epochs: 48,
                 run.policy.input_blur_px: 3.0, run.policy.image_norm: log_local,
                 run.policy.local_norm_px: 12.0,
                 run.train.photometric.regions: {gain: [0.5, 2.0], cells: 4},
                 run.train.photometric.patches: {}}}
  # the band-pass's failing cells are those where the camera clips or darkens the corners (a
  # stop more exposure, vignetting +0.5: the auto-exposure lifts the centre into saturation as
  # the corners darken), which no normalisation undoes and its training images never show:
  # sensor randomisation around the calibrated camera instead of the light variety: exposure
  # up to 2x (clipping; the light variety's fields reached it and held these cells) and the
  # lens's fall-off varied, no fields or pools (what cost the light variety its gusts); and that
  # with the hard shadow edges of the light patches
  - {name: pinhole + camera look + tube x2 + 48 epochs + band-pass + exposure and fall-off variety,
     family: camera, series: candidate, tube_images: {kind: reconstruction, camera: pinhole},
     overrides: {run.camera_look: {}, run.tube_scale: 2.0, run.train.epochs: 48,
                 run.policy.input_blur_px: 3.0, run.policy.image_norm: log_local,
                 run.policy.local_norm_px: 12.0, run.train.photometric.gain: [0.7, 2.0],
                 run.train.photometric.patches: {p_shadow: 0.0, pools: 0, falloff: [0.3, 1.1]}}}
  - {name: pinhole + camera look + tube x2 + 48 epochs + band-pass + exposure and fall-off variety + shadow edges,
     family: camera, series: candidate, tube_images: {kind: reconstruction, camera: pinhole},
     overrides: {run.camera_look: {}, run.tube_scale: 2.0, run.train.epochs: 48,
                 run.policy.input_blur_px: 3.0, run.policy.image_norm: log_local,
                 run.policy.local_norm_px: 12.0, run.train.photometric.gain: [0.7, 2.0],
                 run.train.photometric.patches: {p_shadow: 0.5, pools: 0, falloff: [0.3, 1.1]}}}
  # the first of these, the design chosen on the validation block, on the texture blurred by
  # 8 cm (a real photogrammetry mesh is blurrier than ours; the issue asks >= 80 %)
  - {name: "pinhole + camera look + tube x2 + 48 epochs + band-pass + exposure and fall-off variety, texture blur 8 cm",
     family: "texture blur [m]", level: 0.08, series: remedy,
     tube_images: {kind: degraded, degrade: {blur_m: 0.08}, camera: pinhole},
     overrides: {run.camera_look: {}, run.tube_scale: 2.0, run.train.epochs: 48,
                 run.policy.input_blur_px: 3.0, run.policy.image_norm: log_local,
                 run.policy.local_norm_px: 12.0, run.train.photometric.gain: [0.7, 2.0],
                 run.train.photometric.patches: {p_shadow: 0.0, pools: 0, falloff: [0.3, 1.1]}}}
  # why the chosen design fails there (30 / 35 %) where the low-pass design held (90 / 95 %):
  # each of its two changes alone on the blurred texture, the band-pass input without the
  # sensor variety, and the sensor variety behind the low-pass input without the band-pass
  - {name: "pinhole + camera look + tube x2 + 48 epochs + input low-pass 3 px + retinex 12 px, texture blur 8 cm",
     family: "texture blur [m]", level: 0.08, series: remedy,
     tube_images: {kind: degraded, degrade: {blur_m: 0.08}, camera: pinhole},
     overrides: {run.camera_look: {}, run.tube_scale: 2.0, run.train.epochs: 48,
                 run.policy.input_blur_px: 3.0, run.policy.image_norm: log_local,
                 run.policy.local_norm_px: 12.0}}
  - {name: "pinhole + camera look + tube x2 + 48 epochs + input low-pass 3 px + exposure and fall-off variety, texture blur 8 cm",
     family: "texture blur [m]", level: 0.08, series: remedy,
     tube_images: {kind: degraded, degrade: {blur_m: 0.08}, camera: pinhole},
     overrides: {run.camera_look: {}, run.tube_scale: 2.0, run.train.epochs: 48,
                 run.policy.input_blur_px: 3.0, run.train.photometric.gain: [0.7, 2.0],
                 run.train.photometric.patches: {p_shadow: 0.0, pools: 0, falloff: [0.3, 1.1]}}}
  # the band-pass is what the blur breaks (without the sensor variety: 40 / 40 %): at 3 px the
  # blur's 1.4 px changes the low-pass's sigma by 10 % (3.0 -> 3.3 px), the texture left at
  # 3-12 px by as much, and the retinex weighs that band alone. The same band an octave half
  # lower (4.5-18 px: the blur then changes the sigma by 4.5 %), on the reconstruction and on
  # the blurred texture
  - {name: pinhole + camera look + tube x2 + 48 epochs + band-pass 4.5-18 px + exposure and fall-off variety,
     family: camera, series: candidate, tube_images: {kind: reconstruction, camera: pinhole},
     overrides: {run.camera_look: {}, run.tube_scale: 2.0, run.train.epochs: 48,
                 run.policy.input_blur_px: 4.5, run.policy.image_norm: log_local,
                 run.policy.local_norm_px: 18.0, run.train.photometric.gain: [0.7, 2.0],
                 run.train.photometric.patches: {p_shadow: 0.0, pools: 0, falloff: [0.3, 1.1]}}}
  - {name: "pinhole + camera look + tube x2 + 48 epochs + band-pass 4.5-18 px + exposure and fall-off variety, texture blur 8 cm",
     family: "texture blur [m]", level: 0.08, series: remedy,
     tube_images: {kind: degraded, degrade: {blur_m: 0.08}, camera: pinhole},
     overrides: {run.camera_look: {}, run.tube_scale: 2.0, run.train.epochs: 48,
                 run.policy.input_blur_px: 4.5, run.policy.image_norm: log_local,
                 run.policy.local_norm_px: 18.0, run.train.photometric.gain: [0.7, 2.0],
                 run.train.photometric.patches: {p_shadow: 0.0, pools: 0, falloff: [0.3, 1.1]}}}
  # what the wider band pays for with (its validation envelope: a shadow over a quarter of the
  # room 30 / 12.5 %, gusts at 0.25 m g 60 / 67.5 %) suggests the other remedy: keep the
  # chosen design's training and low-pass the DEPLOYED policy's input more (deploy_blur_px:
  # 3 px in training, sqrt(3^2 + 2.5^2) = 3.9 px in flight), so that the room's frames reach
  # the network blurrier than its training images, never sharper; the same training, seed for
  # seed, on the blurred texture and on the reconstruction
  - {name: "pinhole + camera look + tube x2 + 48 epochs + band-pass + exposure and fall-off variety + deployed blur 2.5 px, texture blur 8 cm",
     family: "texture blur [m]", level: 0.08, series: remedy,
     tube_images: {kind: degraded, degrade: {blur_m: 0.08}, camera: pinhole},
     overrides: {run.camera_look: {}, run.tube_scale: 2.0, run.train.epochs: 48,
                 run.policy.input_blur_px: 3.0, run.policy.deploy_blur_px: 2.5,
                 run.policy.image_norm: log_local,
                 run.policy.local_norm_px: 12.0, run.train.photometric.gain: [0.7, 2.0],
                 run.train.photometric.patches: {p_shadow: 0.0, pools: 0, falloff: [0.3, 1.1]}}}
  - {name: pinhole + camera look + tube x2 + 48 epochs + band-pass + exposure and fall-off variety + deployed blur 2.5 px,
     family: camera, series: candidate, tube_images: {kind: reconstruction, camera: pinhole},
     overrides: {run.camera_look: {}, run.tube_scale: 2.0, run.train.epochs: 48,
                 run.policy.input_blur_px: 3.0, run.policy.deploy_blur_px: 2.5,
                 run.policy.image_norm: log_local,
                 run.policy.local_norm_px: 12.0, run.train.photometric.gain: [0.7, 2.0],
                 run.train.photometric.patches: {p_shadow: 0.0, pools: 0, falloff: [0.3, 1.1]}}}
  # neither remedy chosen, because each moves the band the gusts need: instead, training
  # images SHARPER in that band. An unsharp mask x + a (x - G_2px x), a drawn in [0, 1] on the
  # jittered images not blurred (the earlier sharpening lifted the 1 px band, which the 3 px
  # low-pass discards): at the band-pass's fine end the blurred texture keeps about 0.6 of
  # the room's contrast, the mask lifts it by up to 1.8x. On the blurred texture (35 / 40 %:
  # no better, so not run on the reconstruction)
  - {name: "pinhole + camera look + tube x2 + 48 epochs + band-pass + exposure and fall-off variety + sharpening 2 px, texture blur 8 cm",
     family: "texture blur [m]", level: 0.08, series: remedy,
     tube_images: {kind: degraded, degrade: {blur_m: 0.08}, camera: pinhole},
     overrides: {run.camera_look: {}, run.tube_scale: 2.0, run.train.epochs: 48,
                 run.policy.input_blur_px: 3.0, run.policy.image_norm: log_local,
                 run.policy.local_norm_px: 12.0, run.train.photometric.gain: [0.7, 2.0],
                 run.train.photometric.sharpen: 1.0, run.train.photometric.sharpen_px: 2.0,
                 run.train.photometric.patches: {p_shadow: 0.0, pools: 0, falloff: [0.3, 1.1]}}}
  # a shadow over a quarter of the room (level 1) stays the failing cell: measured open loop
  # (docs/results/shadow-sensitivity/), half of a demonstration frame 3x darker behind a hard
  # edge moves the chosen design's thrust by 0.9-1.4 m/s^2 on average, the whole frame 3x
  # darker by 0.12; in flight its state head reads 1.3-1.9 m too high behind the canopy's edge
  # and it descends into the floor. Shadow edges as augmentation (p_shadow 0.5) left that at
  # 1.1 / 1.5 m/s^2. The paired form: a consistency loss (train.consistency) between half of
  # each batch and a copy under a light step, at two weights
  - {name: pinhole + camera look + tube x2 + 48 epochs + band-pass + exposure and fall-off variety + step consistency 1,
     family: camera, series: candidate, tube_images: {kind: reconstruction, camera: pinhole},
     overrides: {run.camera_look: {}, run.tube_scale: 2.0, run.train.epochs: 48,
                 run.policy.input_blur_px: 3.0, run.policy.image_norm: log_local,
                 run.policy.local_norm_px: 12.0, run.train.photometric.gain: [0.7, 2.0],
                 run.train.photometric.patches: {p_shadow: 0.0, pools: 0, falloff: [0.3, 1.1]},
                 run.train.consistency: {weight: 1.0}}}
  - {name: pinhole + camera look + tube x2 + 48 epochs + band-pass + exposure and fall-off variety + step consistency 4,
     family: camera, series: candidate, tube_images: {kind: reconstruction, camera: pinhole},
     overrides: {run.camera_look: {}, run.tube_scale: 2.0, run.train.epochs: 48,
                 run.policy.input_blur_px: 3.0, run.policy.image_norm: log_local,
                 run.policy.local_norm_px: 12.0, run.train.photometric.gain: [0.7, 2.0],
                 run.train.photometric.patches: {p_shadow: 0.0, pools: 0, falloff: [0.3, 1.1]},
                 run.train.consistency: {weight: 4.0}}}
  # consistency 1 lost the gusts at W's bound (72.5 / 45 %) with a training loss 2.5x the
  # chosen design's: the same at twice the epochs, to see whether that is a matter of fit
  - {name: pinhole + camera look + tube x2 + 96 epochs + band-pass + exposure and fall-off variety + step consistency 1,
     family: camera, series: candidate, tube_images: {kind: reconstruction, camera: pinhole},
     overrides: {run.camera_look: {}, run.tube_scale: 2.0, run.train.epochs: 96,
                 run.policy.input_blur_px: 3.0, run.policy.image_norm: log_local,
                 run.policy.local_norm_px: 12.0, run.train.photometric.gain: [0.7, 2.0],
                 run.train.photometric.patches: {p_shadow: 0.0, pools: 0, falloff: [0.3, 1.1]},
                 run.train.consistency: {weight: 1.0}}}
  # consistency 1 at 96 epochs held the shadow at level 1 and lost the gusts at W's bound: the
  # chosen design at 96 epochs without the loss, to tell the loss's part from the epochs'
  - {name: pinhole + camera look + tube x2 + 96 epochs + band-pass + exposure and fall-off variety,
     family: camera, series: candidate, tube_images: {kind: reconstruction, camera: pinhole},
     overrides: {run.camera_look: {}, run.tube_scale: 2.0, run.train.epochs: 96,
                 run.policy.input_blur_px: 3.0, run.policy.image_norm: log_local,
                 run.policy.local_norm_px: 12.0, run.train.photometric.gain: [0.7, 2.0],
                 run.train.photometric.patches: {p_shadow: 0.0, pools: 0, falloff: [0.3, 1.1]}}}
  # the loss over 96 epochs holds the shadow and costs the gusts at W's bound (75 / 70 %),
  # the same training without it holds the gusts (97.5 / 92.5 %) and not the shadow: the
  # loss at half and a quarter of its weight, to see whether one weight holds both
  - {name: pinhole + camera look + tube x2 + 96 epochs + band-pass + exposure and fall-off variety + step consistency 0.5,
     family: camera, series: candidate, tube_images: {kind: reconstruction, camera: pinhole},
     overrides: {run.camera_look: {}, run.tube_scale: 2.0, run.train.epochs: 96,
                 run.policy.input_blur_px: 3.0, run.policy.image_norm: log_local,
                 run.policy.local_norm_px: 12.0, run.train.photometric.gain: [0.7, 2.0],
                 run.train.photometric.patches: {p_shadow: 0.0, pools: 0, falloff: [0.3, 1.1]},
                 run.train.consistency: {weight: 0.5}}}
  - {name: pinhole + camera look + tube x2 + 96 epochs + band-pass + exposure and fall-off variety + step consistency 0.25,
     family: camera, series: candidate, tube_images: {kind: reconstruction, camera: pinhole},
     overrides: {run.camera_look: {}, run.tube_scale: 2.0, run.train.epochs: 96,
                 run.policy.input_blur_px: 3.0, run.policy.image_norm: log_local,
                 run.policy.local_norm_px: 12.0, run.train.photometric.gain: [0.7, 2.0],
                 run.train.photometric.patches: {p_shadow: 0.0, pools: 0, falloff: [0.3, 1.1]},
                 run.train.consistency: {weight: 0.25}}}
  # the loss over 96 epochs on the texture blurred by 8 cm (the chosen design there: 30 / 35 %)
  - {name: "pinhole + camera look + tube x2 + 96 epochs + band-pass + exposure and fall-off variety + step consistency 1, texture blur 8 cm",
     family: "texture blur [m]", level: 0.08, series: remedy,
     tube_images: {kind: degraded, degrade: {blur_m: 0.08}, camera: pinhole},
     overrides: {run.camera_look: {}, run.tube_scale: 2.0, run.train.epochs: 96,
                 run.policy.input_blur_px: 3.0, run.policy.image_norm: log_local,
                 run.policy.local_norm_px: 12.0, run.train.photometric.gain: [0.7, 2.0],
                 run.train.photometric.patches: {p_shadow: 0.0, pools: 0, falloff: [0.3, 1.1]},
                 run.train.consistency: {weight: 1.0}}}
  # none of the weights holds both the shadow and the gusts: the loss at weight 1 on u alone
  # (train.consistency.state: false), the auxiliary state head left free
  - {name: pinhole + camera look + tube x2 + 96 epochs + band-pass + exposure and fall-off variety + step consistency 1 on u,
     family: camera, series: candidate, tube_images: {kind: reconstruction, camera: pinhole},
     overrides: {run.camera_look: {}, run.tube_scale: 2.0, run.train.epochs: 96,
                 run.policy.input_blur_px: 3.0, run.policy.image_norm: log_local,
                 run.policy.local_norm_px: 12.0, run.train.photometric.gain: [0.7, 2.0],
                 run.train.photometric.patches: {p_shadow: 0.0, pools: 0, falloff: [0.3, 1.1]},
                 run.train.consistency: {weight: 1.0, state: false}}}
  # on u alone the shadow holds and the gusts at W's bound fall further (62.5 / 67.5 %): the
  # loss on the state head alone (train.consistency.u: false), u left free
  - {name: pinhole + camera look + tube x2 + 96 epochs + band-pass + exposure and fall-off variety + step consistency 1 on the state,
     family: camera, series: candidate, tube_images: {kind: reconstruction, camera: pinhole},
     overrides: {run.camera_look: {}, run.tube_scale: 2.0, run.train.epochs: 96,
                 run.policy.input_blur_px: 3.0, run.policy.image_norm: log_local,
                 run.policy.local_norm_px: 12.0, run.train.photometric.gain: [0.7, 2.0],
                 run.train.photometric.patches: {p_shadow: 0.0, pools: 0, falloff: [0.3, 1.1]},
                 run.train.consistency: {weight: 1.0, u: false}}}
  # the main job's design since stop 40 (the loss on the state head over 96 epochs) on the
  # texture blurred by 8 cm (the design before: 30 / 35 %; the loss on both heads: 25 / 30 %)
  - {name: "pinhole + camera look + tube x2 + 96 epochs + band-pass + exposure and fall-off variety + step consistency 1 on the state, texture blur 8 cm",
     family: "texture blur [m]", level: 0.08, series: remedy,
     tube_images: {kind: degraded, degrade: {blur_m: 0.08}, camera: pinhole},
     overrides: {run.camera_look: {}, run.tube_scale: 2.0, run.train.epochs: 96,
                 run.policy.input_blur_px: 3.0, run.policy.image_norm: log_local,
                 run.policy.local_norm_px: 12.0, run.train.photometric.gain: [0.7, 2.0],
                 run.train.photometric.patches: {p_shadow: 0.0, pools: 0, falloff: [0.3, 1.1]},
                 run.train.consistency: {weight: 1.0, u: false}}}
  # the loss on the state head alone over the main job's 48 epochs, at weights 1 and 2: does it
  # hold the shadow without the 96 epochs' training time?
  - {name: pinhole + camera look + tube x2 + 48 epochs + band-pass + exposure and fall-off variety + step consistency 1 on the state,
     family: camera, series: candidate, tube_images: {kind: reconstruction, camera: pinhole},
     overrides: {run.camera_look: {}, run.tube_scale: 2.0, run.train.epochs: 48,
                 run.policy.input_blur_px: 3.0, run.policy.image_norm: log_local,
                 run.policy.local_norm_px: 12.0, run.train.photometric.gain: [0.7, 2.0],
                 run.train.photometric.patches: {p_shadow: 0.0, pools: 0, falloff: [0.3, 1.1]},
                 run.train.consistency: {weight: 1.0, u: false}}}
  - {name: pinhole + camera look + tube x2 + 48 epochs + band-pass + exposure and fall-off variety + step consistency 2 on the state,
     family: camera, series: candidate, tube_images: {kind: reconstruction, camera: pinhole},
     overrides: {run.camera_look: {}, run.tube_scale: 2.0, run.train.epochs: 48,
                 run.policy.input_blur_px: 3.0, run.policy.image_norm: log_local,
                 run.policy.local_norm_px: 12.0, run.train.photometric.gain: [0.7, 2.0],
                 run.train.photometric.patches: {p_shadow: 0.0, pools: 0, falloff: [0.3, 1.1]},
                 run.train.consistency: {weight: 2.0, u: false}}}
  # the light variety on fewer images (photometric p 0.4 instead of 0.8: more images as the
  # calibrated look leaves them), and on twice the tube samples (VSA-200: 60,000, 24 epochs: the same
  # steps as 48 epochs of 30,000): is what the light variety costs under gusts a matter of how
  # many clean images, or how many distinct states, the network sees?
  - {name: pinhole + camera look + tube x2 + 48 epochs + input low-pass 3 px + light variety on 40 %,
     family: camera, series: candidate, tube_images: {kind: reconstruction, camera: pinhole},
     overrides: {run.camera_look: {}, run.tube_scale: 2.0, run.train.epochs: 48,
                 run.policy.input_blur_px: 3.0, run.train.photometric.p: 0.4,
                 run.train.photometric.regions: {gain: [0.5, 2.0], cells: 4},
                 run.train.photometric.patches: {}}}
  - {name: "pinhole + camera look + tube x2 + 60,000 samples + 24 epochs + input low-pass 3 px + light variety",
     family: camera, series: candidate, tube_images: {kind: reconstruction, camera: pinhole},
     overrides: {method: vsa-200+bc, run.camera_look: {}, run.tube_scale: 2.0,
                 run.train.epochs: 24, run.policy.input_blur_px: 3.0,
                 run.train.photometric.regions: {gain: [0.5, 2.0], cells: 4},
                 run.train.photometric.patches: {}}}
