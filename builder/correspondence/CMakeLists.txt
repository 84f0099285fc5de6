# Dense correspondence of scans to the reference (seed paper sections 2.2, 2.3): the multi-channel optical
# flow, the reference mesh, direct matching and bootstrapping, the stage that runs them on a set of scans,
# ground-truth evaluation where scans carry it, and previews.
mm_add_library(mm_correspondence
  SOURCES optical_flow.cc reference_mesh.cc correspondence.cc correspondence_truth.cc correspondence_preview.cc
          correspond_stage.cc
  DEPS mm_builder_core mm_formats_exr mm_opencv TBB::tbb Threads::Threads)

# The peers the flow is measured against (OpenCV DIS and Farneback): tests and benchmarks only.
mm_add_library(mm_flow_baselines SOURCES baselines/peer_flow.cc DEPS mm_correspondence mm_opencv)
