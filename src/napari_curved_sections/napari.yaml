name: napari-curved-sections
display_name: Curved Sections
visibility: public
categories: ["Visualization", "Measurement"]
contributions:
  commands:
    - id: napari-curved-sections.small_phantom
      title: Load the small thorax/head CT phantom
      python_name: napari_curved_sections.plugin.samples:small_phantom
    - id: napari-curved-sections.large_phantom
      title: Load the large thorax/head CT phantom (11 GB virtual)
      python_name: napari_curved_sections.plugin.samples:large_phantom
    - id: napari-curved-sections.colour_phantom
      title: Load the colour (cryosection-like) phantom
      python_name: napari_curved_sections.plugin.samples:colour_phantom
    - id: napari-curved-sections.make_marker_curve_widget
      title: New marker curve
      python_name: napari_curved_sections.plugin._qt.panel:OpenMarker
    - id: napari-curved-sections.make_curve_from_shape_widget
      title: Marker curve from a drawn path
      python_name: napari_curved_sections.plugin._qt.panel:OpenFromPath
    - id: napari-curved-sections.make_ruled_widget
      title: Build a ruled surface
      python_name: napari_curved_sections.plugin._qt.panel:OpenRuled
    - id: napari-curved-sections.make_coons_widget
      title: Build a Coons surface
      python_name: napari_curved_sections.plugin._qt.panel:OpenCoons
    - id: napari-curved-sections.make_flatten_widget
      title: Flatten a surface (flat view linked to 3D)
      python_name: napari_curved_sections.plugin._qt.panel:OpenFlatten
    - id: napari-curved-sections.make_measure_table
      title: Flat-view measurements
      python_name: napari_curved_sections.plugin._qt.panel:OpenMeasure
    - id: napari-curved-sections.make_cpr_widget
      title: Straightened CPR of a curve (flat view linked to 3D)
      python_name: napari_curved_sections.plugin._qt.panel:OpenCPR
    - id: napari-curved-sections.make_cross_sections_widget
      title: Cross-sections along a curve (with the lumen profile)
      python_name: napari_curved_sections.plugin._qt.panel:OpenSections
    - id: napari-curved-sections.make_centerline_widget
      title: Centerline from labels (a new marker curve)
      python_name: napari_curved_sections.plugin._qt.panel:OpenCenterline
    - id: napari-curved-sections.get_reader
      title: Open a curved-sections session (*.curved.json)
      python_name: napari_curved_sections.plugin.persistence:get_reader
    - id: napari-curved-sections.get_scan_reader
      title: Open a NIfTI volume (*.nii, *.nii.gz) or a DICOM series folder
      python_name: napari_curved_sections.plugin.readers:get_reader
    - id: napari-curved-sections.write_session
      title: Save curves, surfaces and flat views as a session (*.curved.json)
      python_name: napari_curved_sections.plugin.persistence:write_curved_json
  readers:
    - command: napari-curved-sections.get_reader
      filename_patterns: ["*.curved.json"]
      accepts_directories: false
    - command: napari-curved-sections.get_scan_reader
      filename_patterns: ["*.nii", "*.nii.gz", "*.dcm", "*.DCM"]
      accepts_directories: true
  writers:
    - command: napari-curved-sections.write_session
      display_name: Curved sections session
      layer_types: ["points*", "surface*", "shapes*", "image*", "vectors*", "labels*"]
      filename_extensions: [".curved.json"]
  sample_data:
    - key: phantom_small
      display_name: Thorax/head CT phantom (small)
      command: napari-curved-sections.small_phantom
    - key: phantom_large
      display_name: Thorax/head CT phantom (large, 11 GB virtual)
      command: napari-curved-sections.large_phantom
    - key: phantom_colour
      display_name: Thorax/head phantom in cryosection colours (RGB)
      command: napari-curved-sections.colour_phantom
  widgets:
    - command: napari-curved-sections.make_marker_curve_widget
      display_name: New marker curve
    - command: napari-curved-sections.make_curve_from_shape_widget
      display_name: Curve from path
    - command: napari-curved-sections.make_ruled_widget
      display_name: Ruled surface
    - command: napari-curved-sections.make_coons_widget
      display_name: Coons surface
    - command: napari-curved-sections.make_flatten_widget
      display_name: Flatten surface
    - command: napari-curved-sections.make_measure_table
      display_name: Flat measurements
    - command: napari-curved-sections.make_cpr_widget
      display_name: Straightened CPR
    - command: napari-curved-sections.make_cross_sections_widget
      display_name: Cross-sections
    - command: napari-curved-sections.make_centerline_widget
      display_name: Centerline from labels
