name: napari-curved-sections
display_name: Curved Sections
visibility: public
categories: ["Visualization", "Measurement"]
contributions:
  commands:
    - id: napari-curved-sections.small_phantom
      title: Load the small thorax/head CT phantom
      python_name: napari_curved_sections.sample_data._contrib:small_phantom
    - id: napari-curved-sections.large_phantom
      title: Load the large thorax/head CT phantom (11 GB virtual)
      python_name: napari_curved_sections.sample_data._contrib:large_phantom
  sample_data:
    - key: phantom_small
      display_name: Thorax/head CT phantom (small)
      command: napari-curved-sections.small_phantom
    - key: phantom_large
      display_name: Thorax/head CT phantom (large, 11 GB virtual)
      command: napari-curved-sections.large_phantom
