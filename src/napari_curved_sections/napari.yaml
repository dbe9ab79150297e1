name: napari-curved-sections
display_name: Curved Sections
visibility: public
categories: ["Visualization", "Measurement"]
contributions:
  commands: []
